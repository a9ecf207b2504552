blockflow: 1
name: safety-flink
description: >
  Duty cycles through the safety system to an fLink PWM block on an emulated register
  image (levels/live.yaml's Running and Emergency); the image file can be deleted mid-run.
domains:
  control: {period: 5ms}
safety: ../levels/flink.yaml
params:
  device: /dev/flink0
blocks:
  pwm:
    type: safety_test_signals
    params: {values: {a: [0.3, 0.3, 0.3, 0.2, 0.2, 0.2], b: [0, 0, 0, 0, 0, 0]}}
  motors:
    type: flink_pwm
    params: {device: "${device}"}
    inputs: {duty_a: pwm.a, duty_b: pwm.b}
