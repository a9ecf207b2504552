blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}, description: "bell"}
# expect: 4:61: YAML syntax error: unacceptable character #x0007: control characters are not allowed (write it as "\x07" in a double-quoted string)
