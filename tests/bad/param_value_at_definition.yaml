blockflow: 1
params:
  pd: {kp: 3.0, kd: -.inf}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  g: {type: gain, params: {k: "${pd.kd}"}, inputs: {u: c.y}}
# a bad value is placed where it is written (and says where it is used)
# expect: 3:21: block 'g' (gain): params: k: Input should be a finite number; or Input should be a valid list (the value of ${pd.kd}, used at tests/bad/param_value_at_definition.yaml:7:31)
