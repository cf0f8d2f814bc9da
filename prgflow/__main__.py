"""``python -m prgflow ...``: the same as the ``prgflow`` console script."""

import sys

from prgflow.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
