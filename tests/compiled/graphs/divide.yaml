blockflow: 1
name: compiled-divide
description: A ramp through 1/u raises at u = 0 (t = 0.02 s), inside a compiled segment.
domains:
  control: {period: 1ms, compile: true}
blocks:
  one: {type: constant, params: {value: 1000.0}}         # dt · u = 1 per tick, exactly
  ramp: {type: integrator, params: {initial: -20.0}, inputs: {u: one.y}}
  scale: {type: gain, params: {k: 1.0}, inputs: {u: ramp.y}}
  inverse: {type: reciprocal, inputs: {u: scale.y}}
  after: {type: gain, params: {k: 2.0}, inputs: {u: inverse.y}}
