"""`python -m blockflow ...`: the same as the `blockflow` command."""

import sys

from .command import console

sys.exit(console())
