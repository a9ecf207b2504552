blockflow: 1
params:
  pd: {kp: 3.0, kd: 0.5, filter: {f0: 10.0}}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  g: {type: gain, params: {k: "${pd.kd}"}, inputs: {u: c.y}}
# a mapping merges into the one it overrides: a key that is not there is a typo, as in the
# dotted form (--set pd.kv=1), not a new param that nothing reads
# set: pd={kv: 1, filter: {f1: 2}}
# expect: --set 'pd={kv: 1, filter: {f1: 2}}':1:5: no parameter 'pd.kv' in tests/bad/set/unknown_key_in_merged_mapping.yaml (did you mean 'pd.kp'?)
# expect: --set 'pd={kv: 1, filter: {f1: 2}}':1:21: no parameter 'pd.filter.f1' in tests/bad/set/unknown_key_in_merged_mapping.yaml (did you mean 'pd.filter.f0'?)
