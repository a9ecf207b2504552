blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  base: &gain_defaults {type: gain, params: {k: 2.0}, inputs: {u: src.y}}
  src: {type: constant, params: {value: 1}}
  g1: {<<: *gain_defaults, params: {kk: 3.0}}
# expect: 6:37: block 'g1' (gain): params: unknown key 'kk' (did you mean 'k'?); allowed: k
