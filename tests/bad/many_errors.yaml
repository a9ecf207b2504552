blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constnat, params: {value: 1}}
  g: {type: gain, inputs: {u: nowhere.y}}
  h: {type: gain}
  a: {type: gain, inputs: {u: b.y}}
  b: {type: gain, inputs: {u: a.y}}
# expect: 4:13: block 'c': unknown block type 'constnat' (did you mean 'constant'?)
# expect: 5:31: 'nowhere.y': no block 'nowhere'
# expect: 6:6: block 'h': input 'u' is not connected
# expect: 7:31: algebraic loop: a -> b -> a (no block on the cycle has state that breaks it; insert a unit_delay or an integrator)
