blockflow: 1
name: safety-liveness
description: >
  faults.yaml's plant behind the watchdog relay under levels/live.yaml (missed ticks and
  stalls are faults), with a second domain whose block can sleep (a stalled domain).
domains:
  control: {period: 5ms, default: true}
  slow: {period: 10ms}
safety: ../levels/live.yaml
params:
  sleep: 0.0
  from_tick: 0
  ticks: 0
  slow_sleep: 0.0
blocks:
  pwm:
    type: safety_test_signals
    params: {values: {a: [0.3, 0.3, 0.3, 0.2, 0.2, 0.2], b: [0, 0, 0, 0, 0, 0]}}
  sleeper:
    type: safety_test_sleeper
    params: {sleep: "${sleep}", from_tick: "${from_tick}", ticks: "${ticks}"}
  relay: {type: watchdog_relay, params: {timeout: 15ms}}
  plant:
    type: robot_plant
    inputs: {duty_a: pwm.a, duty_b: pwm.b, power: relay.power}
  other:
    type: safety_test_sleeper
    domain: slow
    params: {sleep: "${slow_sleep}", from_tick: 10, ticks: 1}
