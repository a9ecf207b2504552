"""The OmniMoBot's numbers (reference/OMNIMOBOT.md, thesis ch. 2 and Table 5).

Block parameter models take their defaults from here, so a graph states only what differs.
Axes 0..2 drive the wheels, 3..5 steer them.
"""

import math

WHEEL_RADIUS = 0.05                      # R [m]
ECCENTRICITY = 0.096505                  # d [m], steering axis to contact point
AXIS_RADIUS = 0.392598183                # l [m], centre P to each steering axis
AXIS_DIRECTIONS = ((1.0, 0.0), (-0.5, math.sqrt(3) / 2), (-0.5, -math.sqrt(3) / 2))
AXIS_POSITIONS = tuple((AXIS_RADIUS * x, AXIS_RADIUS * y) for x, y in AXIS_DIRECTIONS)

GEAR_DRIVE = 2 * 4 * 2.25                # 18
GEAR_STEER = 12.25 * 3                   # 36.75
GEAR_RATIOS = (GEAR_DRIVE,) * 3 + (GEAR_STEER,) * 3

# Maxon RE 40 148867 (Table 5)
MOTOR_RESISTANCE = 0.299                 # R_a [Ohm]
MOTOR_INDUCTANCE = 0.0823e-3             # L [H]
MOTOR_KM = 0.0302                        # torque constant [Nm/A] = back-EMF constant [Vs/rad]
MOTOR_INERTIA = 1.42e-5                  # rotor [kg m^2]
MOTOR_NOMINAL_TORQUE = 0.177             # [Nm]
MOTOR_TORQUE_LIMIT = 3 * 0.177           # 0.531 Nm at the motor
ENCODER_TICKS = 1024                     # per motor revolution

RATE_LIMITS = (41.8,) * 3 + (20.5,) * 3  # [rad/s] at the gear outputs
MASS_MATRIX = (0.03426,) * 3 + (0.06672,) * 3   # (2-55) diagonal [kg m^2] at the gear outputs

BRIDGE_VOLTAGE = 24.0                    # [V]
DUTY_LIMIT = 0.95                        # (4.3.1.3)

HOMING_SENSOR_ANGLES = (1.776, 2.833, 5.6997)   # [rad] steering axes 1..3
HOMING_RATE = 0.2                        # [rad/s] (m-file)

G = 9.81
