"""`python -m blockflow ...`: the same as the `blockflow` command."""

import sys

from .cli import console

sys.exit(console())
