blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: !!python/object/apply:os.system [echo hi]}}
# expect: 4:39: unknown tag '!!python/object/apply:os.system': only the YAML core tags are allowed (!!str, !!int, !!float, !!bool, !!null, !!seq, !!map)
