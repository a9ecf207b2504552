blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: [1, 2]}}
  s:
    type: saturation
    params: {lower: [0, -.inf], upper: .nan}
    inputs: {u: c.y}
# expect: 7:40: block 's' (saturation): params: upper: Value error, a limit must be a number or ±inf (.inf, -.inf for none), not nan; or Input should be a valid list
