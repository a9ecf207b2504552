blockflow: 1
name: tune-retune-fails
description: >
  A block whose retune hook raises for k above 10 (tests/failing_block.py), beside a PD
  (tests/test_tune.py).
domains:
  control: {period: 10ms}
blocks:
  source: {type: constant, params: {value: 1.0}}
  fails: {type: retune_fails, inputs: {u: source.y}}
  pd: {type: pd, params: {kp: 2.0, kd: 0.1}, inputs: {ref: source.y, actual: fails.y}}
