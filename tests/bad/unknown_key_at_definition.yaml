blockflow: 1
params:
  gains: {kp: 2.0, kdd: 0.1}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  pd: {type: pd, params: "${gains}", inputs: {ref: c.y, actual: c.y}}
# expect: 3:20: block 'pd' (pd): params: unknown key 'kdd' (did you mean 'kd'?); allowed: kp, kd, f0, D, derivative (used at tests/bad/unknown_key_at_definition.yaml:7:26)
