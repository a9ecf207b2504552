blockflow: 1
params:
  pd: {kp: 3.0, kd: 0.5}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  g: {type: gain, params: {k: "${pd.kd}"}, inputs: {u: c.y}}
# a mapping param given a list, or text that is not YAML: said at the argument, not as the
# file's ${pd.kd} naming nothing
# set: pd=[1, 2]
# expect: --set 'pd=[1, 2]':1:4: 'pd' is a mapping in tests/bad/set/mapping_given_no_mapping.yaml (keys: kp, kd); give a mapping, pd={KEY: VALUE}, or one of its keys, pd.KEY=VALUE
