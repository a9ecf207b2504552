blockflow: 1
params:
  pd: {kp: 3.0, kd: 0.5}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  g: {type: gain, params: {k: "${pd.kd}"}, inputs: {u: c.y}}
# set: pd.kv=1
# expect: --set pd.kv=1:1:1: no parameter 'pd.kv' in tests/bad/set/unknown_param.yaml (did you mean 'pd.kp'?)
