blockflow: 1
params:
  pd: {kp: 3.0, kd: 0.5}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  g: {type: gain, params: {k: "${pd.kd}"}, inputs: {u: c.y}}
# set: pd={kp: 1
# expect: --set 'pd={kp: 1':1:10: YAML syntax error: expected ',' or '}', but got '<stream end>' (while parsing a flow mapping at line 1): 'pd' is a mapping in tests/bad/set/mapping_given_text_not_yaml.yaml (keys: kp, kd); give a mapping, pd={KEY: VALUE}, or one of its keys, pd.KEY=VALUE
