blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  description: a: b
# expect: 5:17: YAML syntax error: mapping values are not allowed here
