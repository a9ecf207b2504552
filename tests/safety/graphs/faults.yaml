blockflow: 1
name: safety-faults
description: the real plant behind the watchdog relay, a block that fails or sleeps
domains:
  control: {period: 5ms}
safety: ../levels/small.yaml
params:
  sleep: 0.0
  from_tick: 0
  pattern: []                  # the sleeper's ticks (repeated) when not empty
  fail_at: 1000000
blocks:
  pwm:
    type: safety_test_signals
    params: {values: {a: [0.3, 0.3, 0.3, 0.2, 0.2, 0.2], b: [0, 0, 0, 0, 0, 0]}}
  trouble: {type: safety_test_raiser, params: {at_tick: "${fail_at}", once: true}}
  sleeper: {type: safety_test_sleeper, params: {sleep: "${sleep}", from_tick: "${from_tick}",
                                                   pattern: "${pattern}"}}
  relay: {type: watchdog_relay, params: {timeout: 15ms}}
  plant:
    type: robot_plant
    inputs: {duty_a: pwm.a, duty_b: pwm.b, power: relay.power}
