blockflow: 1
name: stamps
description: >
  Every stamp policy and root mix: a source chain (clock), held state (self) mixed with the
  clock and with a transition from a slower domain (self), a switch (self).
domains:
  control: {period: 1ms}
  slow: {period: 7ms}
blocks:
  ramp: {type: profile, domain: slow, params: {times: [0, 1], values: [0, 1]}}
  slow_gain: {type: gain, domain: slow, params: {k: 2.0}, inputs: {u: ramp.y}}
  seen: {type: transition, domain: control, inputs: {u: slow_gain.y}}
  one: {type: constant, domain: control, params: {value: [1.0, 2.0]}}
  scaled: {type: gain, domain: control, params: {k: 0.5}, inputs: {u: one.y}}
  held: {type: integrator, domain: control, params: {initial: [0.0, 0.0]}, inputs: {u: scaled.y}}
  mixed: {type: sum, domain: control, params: {signs: "+-"}, inputs: {u0: held.y, u1: scaled.y}}
  late: {type: gain, domain: control, params: {k: 3.0}, inputs: {u: held.y}}
  late_seen: {type: mux, domain: control, params: {sizes: [2, 1]}, inputs: {u0: late.y, u1: seen.y}}
  parts: {type: demux, domain: control, params: {sizes: [1, 2]}, inputs: {u: late_seen.y}}
  pick: {type: switch, domain: control, params: {n: 2, by_input: true},
         inputs: {u0: parts.y0, u1: seen.y, index: seen.y}}
  after_pick: {type: lowpass, domain: control, params: {alpha: 0.5}, inputs: {u: pick.y}}
  delayed: {type: unit_delay, domain: control, params: {initial: 0.0}, inputs: {u: after_pick.y}}
  rate: {type: differentiator, domain: control, inputs: {u: delayed.y}}
  integral_of_rate: {type: integrator, domain: control, params: {initial: 1.0}, inputs: {u: rate.y}}
