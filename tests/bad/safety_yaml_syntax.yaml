blockflow: 1
domains: {control: {period: 1ms}}
safety: sub/levels_syntax.yaml
blocks:
  c: {type: constant, params: {value: 1}}
# expect: sub/levels_syntax.yaml:4:25: YAML syntax error: expected the node content, but found '}' (while parsing a flow node at line 4)
