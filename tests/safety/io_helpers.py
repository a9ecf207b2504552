"""The joystick test helpers of tests/io/test_joystick.py, for the safety tests."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))

from test_joystick import init_state, open_pty_at, wait_for  # noqa: E402,F401
