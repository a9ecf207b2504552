"""The OmniMoBot's numbers (reference/OMNIMOBOT.md, thesis ch. 2, 4 and Table 5).

Block parameter models take their defaults from here, so a graph states only what differs.
Axes 0..2 drive the wheels, 3..5 steer them. Import them from here (the blocks and the
simulation's plants do).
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

G = 9.81                                 # [m/s^2]

# ---- the balanced rod (m-file, Appendix A II) ---------------------------------------------
ROD_D = 0.08                             # [m] point to centre of mass (m-file `d`)
ROD_J = 0.00038                          # [kg m^2] about the centre of mass (m-file `Jstab`)
ROD_M = 0.037                            # [kg] (m-file `mstab`)
ROD_L = 0.324                            # [m] point to tip (m-file `lstab`)

# ---- the Hall sensor board under the rod's point (Appendix D IV, 4.3.1.1, 4.5.1) -----------
HALL_MEANS = (2020.0, 2013.0, 2044.0, 2028.0)   # [counts] Hall0..Hall3 without the rod
HALL_SCALE = 0.00175                     # [rad/count] (0-6)
PRESENCE_SUM = 8400.0                    # [counts] rod present at or above (4.3.1.1)
ANGLE_OFFSET = (0.0, 0.024)              # [rad] added by the calibration (4.5.1)
ADC_MAX = 4095.0                         # 12 bit

# Model assumptions (the thesis gives no numbers for these):
MAGNET = 150.0            # [counts] the magnet's raise of every sensor: sum 8105 -> 8705
LIMIT_ANGLE = 0.4         # [rad] largest balanceable angle behind the default sensor limits
SENSOR_LIMITS = tuple(m + MAGNET - LIMIT_ANGLE / (2 * HALL_SCALE) for m in HALL_MEANS)
"""Per-sensor lower limits [counts]: a sensor the magnet moved away from by more than
LIMIT_ANGLE reads below its limit (4.3.1.1: 'if one of these values is undercut, the angle is
too large'). Derived from the simulation's model: mean + MAGNET - 0.4 / (2 * 0.00175),
i.e. mean + 35.7."""

# ---- the laser scanner (4.4.1) ------------------------------------------------------------
SCANNER_DISTANCE = 0.2075                # [m] |P_OS|, robot centre P to the scanner (4-6)
PHI_LS = math.pi                         # [rad] {S'} against {L} (4-11): the scanner looks back
SCANNER_OFFSET = (SCANNER_DISTANCE, 0.0)
"""^S'P_OS [m]: the scanner's origin in {S'} (4-6); it sits 0.2075 m ahead of the centre P."""
SCANNER_MOUNT = (-SCANNER_DISTANCE, 0.0, PHI_LS)
"""The scanner in {L}: x, y [m], heading [rad]. {S'} is {L} turned by phi_LS = pi (4-11) and
the scanner sits at P_OS = (0.2075, 0) in {S'} (4-6), i.e. at (-0.2075, 0) in {L}."""
