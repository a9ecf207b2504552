blockflow: 1
params:
  pd: {kp: 3.0, kd: 0.5}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  p: {type: gain, params: {k: "${pd.kp}"}, inputs: {u: c.y}}
  d: {type: gain, params: {k: "${pd.kd}"}, inputs: {u: c.y}}
# the merged mapping keeps pd.kd; its bad pd.kp is placed in the --set argument
# set: pd={kp: .nan}
# expect: --set 'pd={kp: .nan}':1:9: block 'p' (gain): params: k: Input should be a finite number; or Input should be a valid list (the value of ${pd.kp}, used at tests/bad/set/bad_merged_value.yaml:7:31)
