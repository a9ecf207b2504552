blockflow: 1
domains:
  control: {period: 1ms}
  laser: {period: 170ms}
blocks:
  scan: {type: constant, domain: laser, params: {value: 1}}
  g: {type: gain, domain: control, inputs: {u: scan.y}}
  a: {type: gain, domain: control, inputs: {u: b.y}}
  b: {type: gain, domain: control, inputs: {u: a.y}}
  twist: {type: constant, domain: control, params: {value: [1.0, 0.0, 0.5]}}
  torque: {type: gain, domain: control, params: {k: [[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0]]}, inputs: {u: twist.y}}
# expect: 7:48: block 'g' (domain 'control'): input 'u' reads 'scan.y' from domain 'laser'; a connection across domains must go through a transition block
# expect: 8:48: algebraic loop: a -> b -> a (no block on the cycle has state that breaks it; insert a unit_delay or an integrator)
# expect: 11:108: block 'torque': input 'u' expects shape (6,) but 'twist.y' has shape (3,)
