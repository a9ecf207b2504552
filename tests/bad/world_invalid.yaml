blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  pose: {type: constant, params: {value: [0.0, 0.0, 0.0]}}
  clearance: {type: world_clearance, params: {world: tests/bad/sub/world_invalid.yaml}, inputs: {pose: pose.y}}
# expect: sub/world_invalid.yaml:2:3: world: walls: Value error, wall 0 needs at least two points, got 1
# expect: sub/world_invalid.yaml:4:28: world: boxes.0.size: Value error, box size must be positive, got (0.0, 1.0)
