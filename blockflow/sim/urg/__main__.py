"""python -m blockflow.sim.urg --pty | --tcp [PORT] …: see `cli`."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
