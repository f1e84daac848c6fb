"""``python -m flexmanip``: the same as the ``flexmanip`` command."""

import sys

from .cli import main

if __name__ == "__main__":  # pragma: no branch
    sys.exit(main())
