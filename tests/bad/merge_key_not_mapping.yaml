blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {<<: 1.0, value: 1}}
# expect: 4:32: a merge key '<<' takes a mapping or a list of mappings (e.g. '<<: *defaults')
