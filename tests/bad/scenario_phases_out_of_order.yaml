blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  zero: {type: constant, params: {value: [0.0, 0.0]}}
  score:
    type: scenario
    params:
      phases: {rest: 0s, square: 11s, tap: 8s}
    inputs: {tip_ref: zero.y, pose: zero.y, rod_tip: zero.y, phi: zero.y}
# expect: 8:15: block 'score' (scenario): params: phases: Value error, phases must be in the order of their starts, got rest: 0 s, square: 11 s, tap: 8 s
