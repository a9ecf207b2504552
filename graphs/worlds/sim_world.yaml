# The room of graphs/sim.yaml. The scripted path (the tip drives a 0.75 m square from the
# origin: +x, +y, -x, -y, turning at 0.5 rad/s) passes every box inside the avoidance's
# danger zone (R = 1 m; the nearest, 0.56 m, is box A at the end of the +x leg) but never
# so that its radial limit (4-9) binds: the scripted square stays exactly as scripted (the
# issue-4 figures of tests/test_sim.py compare the turning and the straight square to 3 mm,
# and the scanner, turning with the robot, sees the boxes differently in the two runs).
# Obstacles on the path: tests/test_sim_avoidance.py, or --set laser.world=...
# Units: m, rad; world frame {G}. Format: blockflow/sim/world.py.
walls:
  - [[-2.0, -2.0], [3.0, -2.0], [3.0, 2.8], [-2.0, 2.8], [-2.0, -2.0]]
boxes:
  - {center: [1.55, 0.45], size: [0.4, 0.5]}               # A: beyond the +x leg, beside +y
  - {center: [0.35, 1.6], size: [0.5, 0.3]}                # B: beyond the +y leg
  - {center: [-0.85, 0.95], size: [0.3, 0.3]}              # C: beyond the -x leg
  - {center: [-0.6, -0.9], size: [0.5, 0.3], angle: 0.5}   # D: behind the start
