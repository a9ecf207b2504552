blockflow: 1
name: tune-two-domains
description: >
  One command retunes blocks in two domains (tests/test_tune.py): the PD in control, a gain
  in slow; levels.yaml forbids tuning while Locked.
domains:
  control: {period: 10ms, default: true}
  slow: {period: 10ms}
safety: levels.yaml
blocks:
  setpoint: {type: constant, params: {value: 1.0}}
  pd: {type: pd, params: {kp: 2.0, kd: 0.1}, inputs: {ref: setpoint.y, actual: plant.y}}
  plant: {type: integrator, inputs: {u: pd.y}}
  source: {type: constant, domain: slow, params: {value: 1.0}}
  g: {type: gain, domain: slow, params: {k: 1.0}, inputs: {u: source.y}}
