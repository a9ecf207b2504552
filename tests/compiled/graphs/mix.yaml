blockflow: 1
name: compiled-mix
description: >
  Kernels around a block without one (the matrix gain runs numpy's dot in Python): two
  compiled segments, the second reading the Python block's vector output.
domains:
  control: {period: 1ms, compile: true}
blocks:
  v: {type: constant, params: {value: [1.0, 2.0, 3.0]}}
  ramp: {type: constant, params: {value: 2.0}}
  g1: {type: gain, params: {k: 1.5}, inputs: {u: ramp.y}}
  m: {type: gain, params: {k: [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]}, inputs: {u: v.y}}
  ge: {type: gain, params: {k: [0.5, -1.0]}, inputs: {u: m.y}}
  g2: {type: gain, params: {k: -2.0}, inputs: {u: g1.y}}
run: {duration: 0.05s, clock: sim}
