"""Fig. 4 of the paper: swing-up success and time to the up-state over the RankSVM's C and
1/sigma^2, in both readings of the kernel's units (features scaled to [0, 1], or the paper's
theta in rad and theta_dot in rad/s), beside the control (the planner on a constant U).

    python agents/pendulum_sensitivity.py --quick
    python agents/pendulum_sensitivity.py --Cs 1e-5,1e-3,1,1e3 --gammas 0.1,0.5,1.7,2.7,10 --runs 10
    python agents/pendulum_sensitivity.py --units paper
    python agents/pendulum_sensitivity.py --cds default --units scaled --Cs 1e-2,0.1,1
"""

from __future__ import annotations

import sys

from aipol_mj import experiments
from aipol_mj.experiments import pendulum
from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import experiment_parser, parse_list, run_experiment


def main(argv=None) -> int:
    parser = experiment_parser(experiments.PENDULUM, __doc__.splitlines()[0])
    parser.add_argument("--Cs", help="comma-separated RankSVM C values (> 0)")
    parser.add_argument("--gammas", help="comma-separated 1/sigma^2 values (> 0)")
    parser.add_argument("--runs", type=int, help="runs (seeds) per cell")
    parser.add_argument("--units", help="comma-separated feature units: scaled, paper")
    parser.add_argument(
        "--cds", choices=sorted(pendulum.CDS),
        help="the CDs: Fig. 4's single neutral CD (paper, the default) or the package's",
    )

    def grid(args):
        units = tuple(args.units.split(",")) if args.units else None
        return {
            "Cs": parse_list(args.Cs),
            "gammas": parse_list(args.gammas),
            "runs": args.runs,
            "units": units,
            "cds": args.cds,
        }

    return run_experiment(experiments.PENDULUM, parser, grid, argv)


if __name__ == "__main__":
    sys.exit(run_script(main))
