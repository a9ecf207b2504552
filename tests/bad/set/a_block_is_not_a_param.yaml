blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  g: {type: gain, params: {k: 2.0}, inputs: {u: c.y}}
# set: g=3
# expect: --set g=3:1:1: 'g' is a block: give one of its parameters, g.NAME
