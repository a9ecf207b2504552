blockflow: 1
name: tune-light
description: >
  A light graph to retune while it runs (tests/test_tune*.py): a PD drives an integrator
  to a setpoint through a saturation; the levels file forbids tuning while Locked.
params:
  gains: {kp: 2.0, kd: 0.1}    # the PD's gains
  limit: 1.0                   # the saturation's limit
domains:
  control: {period: 10ms}
safety: levels.yaml
blocks:
  setpoint: {type: constant, params: {value: 1.0}}
  pd:
    type: pd
    params: {kp: "${gains.kp}", kd: "${gains.kd}"}
    inputs: {ref: setpoint.y, actual: plant.y}
  limit: {type: saturation, params: {lower: "${-limit}", upper: "${limit}"}, inputs: {u: pd.y}}
  plant: {type: integrator, inputs: {u: limit.y}}
