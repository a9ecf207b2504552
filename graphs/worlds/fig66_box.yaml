# Driving straight at a box (thesis Fig. 66). The robot starts at the origin driving along
# +x of {G}; the 0.5 m box's centre is 3 m ahead and 0.35 m to the right, so without
# avoidance the robot's disc of r = 0.4 m would hit its corner (0.35 < 0.25 + 0.4); with it,
# the robot slides round the box, then stops at the end wall (x = 9).
# Units: m, rad; world frame {G}. Format: blockflow/sim/world.py.
walls:
  - [[-2.0, -3.0], [9.0, -3.0], [9.0, 3.0], [-2.0, 3.0], [-2.0, -3.0]]
boxes:
  - {center: [3.0, -0.35], size: [0.5, 0.5]}
