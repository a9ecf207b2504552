blockflow: 1
params:
  mode: 0
domains: {control: {period: 1ms}}
blocks:
  a: {type: constant, params: {value: 1}}
  b: {type: constant, params: {value: 2}}
  s: {type: switch, params: {selected: "${mode}"}, inputs: {u0: a.y, u1: b.y}}
# a check of the block's params together has no one value to point at: it is placed at the
# params and names the --set that gave a value of them (it named the file only)
# set: mode=5
# expect: 8:29: block 's' (switch): params: Value error, selected 5 is not one of the inputs u0..u1 (with --set mode=5)
