"""``python -m wheelset.cli``: the ``wheelset`` command."""

import sys

from .main import main

if __name__ == "__main__":  # not when a documentation tool imports it
    sys.exit(main())
