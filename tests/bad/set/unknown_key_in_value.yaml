blockflow: 1
params:
  gains: {kp: 2.0, kd: 0.1}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  pd: {type: pd, params: "${gains}", inputs: {ref: c.y, actual: c.y}}
# a key the param does not have, merged in by --set: placed in the argument
# set: gains={kpp: 3}
# expect: --set 'gains={kpp: 3}':1:8: no parameter 'gains.kpp' in tests/bad/set/unknown_key_in_value.yaml (did you mean 'gains.kp'?)
