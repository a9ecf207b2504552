blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  g: {type: gain, params: {k: 2.0}, inputs: {u: c.y}}
# set: g.k=.inf
# expect: --set g.k=.inf:1:5: block 'g' (gain): params: k: Input should be a finite number; or Input should be a valid list (used at tests/bad/set/bad_block_value.yaml:5:31)
