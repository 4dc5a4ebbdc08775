"""Fig. 2 of the paper: the fraction of bicycle runs that balance, against the number and length
of the counter-demonstrations, for Table 1's recipe and the defaults, on both bicycles.

    python agents/bicycle_cds.py --quick
    python agents/bicycle_cds.py --n-cds 1,5,20 --cd-lengths 2,5,10 --runs 100 --steps 30000
    python agents/bicycle_cds.py --recipes default --models reference --runs 20
"""

from __future__ import annotations

import sys

from aipol_mj import experiments
from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import experiment_parser, parse_list, run_experiment


def _names(text):
    return None if text is None else tuple(part.strip() for part in text.split(",") if part)


def main(argv=None) -> int:
    parser = experiment_parser(experiments.BICYCLE, __doc__.splitlines()[0])
    parser.add_argument("--n-cds", help="comma-separated numbers of CDs (>= 1)")
    parser.add_argument("--cd-lengths", help="comma-separated CD lengths (>= 2)")
    parser.add_argument("--runs", type=int, help="runs (seeds) per cell")
    parser.add_argument("--steps", type=int, help="steps a run must balance")
    parser.add_argument("--recipes", help="comma-separated: paper (Table 1), default")
    parser.add_argument("--models", help="comma-separated bicycles: mujoco, reference")
    parser.add_argument(
        "--target-cells",
        help="extra cells with CDs from the equilibrium start, as N:LENGTH pairs (e.g. 1:5); "
        "'none' for none",
    )

    def grid(args):
        cells = None
        if args.target_cells is not None:
            text = args.target_cells.strip()
            cells = (
                ()
                if text == "none"
                else tuple(
                    parse_list(pair.replace(":", ","), int) for pair in text.split(",") if pair
                )
            )
        return {
            "n_cds": parse_list(args.n_cds, int),
            "cd_lengths": parse_list(args.cd_lengths, int),
            "runs": args.runs,
            "steps": args.steps,
            "target_cells": cells,
            "recipes": _names(args.recipes),
            "models": _names(args.models),
        }

    return run_experiment(experiments.BICYCLE, parser, grid, argv)


if __name__ == "__main__":
    sys.exit(run_script(main))
