"""The block library, by field: `core` (any diagram) and `omnimobot` (the robot's own)."""
