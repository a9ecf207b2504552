"""The OmniMoBot's blocks, by field: its numbers (`robot`) and caster maths (`caster`),
kinematics, drive, homing, the rod's control and Hall calibration, laser avoidance."""
