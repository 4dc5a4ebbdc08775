"""``python -m aipol_mj.cli``: the ``aipol-mj`` command."""

import sys

from aipol_mj.cli import main

if __name__ == "__main__":
    sys.exit(main())
