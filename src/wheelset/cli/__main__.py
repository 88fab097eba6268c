"""``python -m wheelset.cli``: the ``wheelset`` command."""

import sys

from .main import main

sys.exit(main())
