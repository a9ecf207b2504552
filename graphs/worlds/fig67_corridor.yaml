# A blocked corridor (thesis Fig. 67): 1.2 m wide along +x of {G}, closed 3 m ahead of the
# robot's start at the origin; with r = 0.4 m it stops about 2.6 m in.
# Units: m, rad; world frame {G}. Format: blockflow/sim/world.py.
walls:
  - [[-1.0, 0.6], [3.0, 0.6], [3.0, -0.6], [-1.0, -0.6]]
