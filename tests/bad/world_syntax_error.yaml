blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  pose: {type: constant, params: {value: [0.0, 0.0, 0.0]}}
  clearance: {type: world_clearance, params: {world: tests/bad/sub/world_syntax.yaml}, inputs: {pose: pose.y}}
# expect: sub/world_syntax.yaml:3:1: YAML syntax error: expected ',' or ']', but got '<scalar>' (while parsing a flow sequence at line 2)
