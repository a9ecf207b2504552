blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  g: {type: gain, params: {k: 2.0}, inputs: {u: c.y}}
# set: g.kk=3
# expect: --set g.kk=3:1:1: block 'g' (gain) has no parameter 'kk' (did you mean 'k'?); its params: k
