blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: !foo 1}}
# expect: 4:39: unknown tag '!foo': only the YAML core tags are allowed (!!str, !!int, !!float, !!bool, !!null, !!seq, !!map)
