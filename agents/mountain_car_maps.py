"""Fig. 3 of the paper: the mountain car's CD, U, SARSA's value, the policy maps of pi_U, pi_Q
and SARSA, and one AIPoL trajectory over the (position, velocity) plane.

    python agents/mountain_car_maps.py --quick
    python agents/mountain_car_maps.py --friction 0.01 --resolution 61 --runs 2
"""

from __future__ import annotations

import sys

from aipol_mj import experiments
from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import experiment_parser, run_experiment


def main(argv=None) -> int:
    parser = experiment_parser(experiments.MAPS, __doc__.splitlines()[0])
    parser.add_argument("--friction", type=float, help="friction in [0, 0.05]")
    parser.add_argument("--resolution", type=int, help="grid points per axis (>= 3)")
    parser.add_argument("--runs", type=int, help="representative runs (seeds)")

    def grid(args):
        return {"friction": args.friction, "resolution": args.resolution, "runs": args.runs}

    return run_experiment(experiments.MAPS, parser, grid, argv)


if __name__ == "__main__":
    sys.exit(run_script(main))
