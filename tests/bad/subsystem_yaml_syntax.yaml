blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  s: {type: subsystem, file: sub/syntax_inner.yaml, inputs: {u: c.y}}
# expect: sub/syntax_inner.yaml:7:1: YAML syntax error: expected ',' or '}', but got '<stream end>' (while parsing a flow mapping at line 6) (the subsystem of block 's', tests/bad/subsystem_yaml_syntax.yaml:5:30)
