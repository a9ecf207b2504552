# A 6 m x 4 m room with two boxes; the robot starts at the origin facing +x.
# Units: m, rad; world frame {G}. Format: blockflow/sim/world.py.
walls:
  - [[-2.0, -2.0], [4.0, -2.0], [4.0, 2.0], [-2.0, 2.0], [-2.0, -2.0]]
boxes:
  - {center: [2.0, 0.6], size: [0.4, 0.4]}
  - {center: [1.0, -1.2], size: [0.6, 0.3], angle: 0.5}
