"""``python -m aipol_mj``: the ``aipol-mj`` command (`aipol_mj.cli.main`)."""

import sys

from aipol_mj.cli import main

if __name__ == "__main__":
    sys.exit(main())
