"""Fig. 1 of the paper: mountain car steps to the goal against friction.

Model-based AIPoL, model-free AIPoL and SARSA(lambda), mean and standard deviation over runs:

    python agents/mountain_car_friction.py --quick
    python agents/mountain_car_friction.py --frictions 0,0.005,0.01,0.015,0.02 --runs 20
"""

from __future__ import annotations

import sys

from aipol_mj import experiments
from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import experiment_parser, parse_list, run_experiment


def main(argv=None) -> int:
    parser = experiment_parser(experiments.FRICTION, __doc__.splitlines()[0])
    parser.add_argument("--frictions", help="comma-separated frictions in [0, 0.05]")
    parser.add_argument("--methods", help=f"comma-separated subset of {experiments.METHODS}")
    parser.add_argument("--runs", type=int, help="runs (seeds) per friction and method")

    def grid(args):
        methods = (
            None
            if args.methods is None
            else tuple(m.strip() for m in args.methods.split(",") if m.strip())
        )
        return {"frictions": parse_list(args.frictions), "methods": methods, "runs": args.runs}

    return run_experiment(experiments.FRICTION, parser, grid, argv)


if __name__ == "__main__":
    sys.exit(run_script(main))
