blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  pose: {type: constant, params: {value: [0.0, 0.0, 0.0]}}
  clearance: {type: world_clearance, params: {world: tests/bad/sub/world_nan.yaml}, inputs: {pose: pose.y}}
# expect: sub/world_nan.yaml:2:15: world: walls.0.1.0: Input should be a finite number
# expect: sub/world_nan.yaml:4:18: world: boxes.0.center.1: Input should be a finite number
