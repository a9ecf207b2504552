blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  s: {type: subsystem, file: ../sub/good_inner.yaml, inputs: {u: c.y}}
# a parameter of a block inside the subsystem, misspelt
# set: s.g.kk=3
# expect: --set s.g.kk=3:1:1: block 's.g' (gain) has no parameter 'kk' (did you mean 'k'?); its params: k
