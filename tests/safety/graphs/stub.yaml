blockflow: 1
name: safety-stub
description: >
  The names safety/levels.yaml expects, with test blocks where the robot has sensors, so
  that every level and transition can be driven by hand: the "controller" duty cycles are
  constants the test sets, the plant records the duty cycles and motor power it is given.
domains:
  control: {period: 2.5ms}
safety: ../levels/flat.yaml
blocks:
  buttons: {type: operator_panel, params: {estop_ok: false}}
  pendulum:
    type: safety_test_signals
    params: {values: {rod_present: 0, angle_ok: 1}}
  pwm:
    type: safety_test_signals
    params: {values: {a: [0.5, 0.4, 0.3, 0, 0, 0.9], b: [0, 0, 0, 0.2, 0.6, 0]}, lag_ns: 400000}
  relay: {type: watchdog_relay, params: {timeout: 10ms}}
  plant:
    type: safety_test_signals
    params:
      values: {homing_sensor: [0, 0, 0]}
      inputs: {duty_a: 6, duty_b: 6, power: 0}
    inputs: {duty_a: pwm.a, duty_b: pwm.b, power: relay.power}
  q: {type: constant, params: {value: [0, 0, 0, 0, 0, 0]}}
  homing_rates: {type: constant, params: {value: [0, 0, 0, 0.2, 0.2, 0.2]}}
  homing_switch: {type: switch, inputs: {u0: q.y, u1: homing_rates.y}}
  offset: {type: offset, inputs: {q: q.y}}
  joint_controller:
    type: joint_controller
    inputs: {qd_soll: homing_switch.y, q: offset.out, qd: q.y}
  homing: {type: homing, inputs: {tau: joint_controller.tau}}
  twist: {type: constant, params: {value: [0, 0, 0]}}
  mode: {type: switch, inputs: {u0: twist.y, u1: twist.y}}
  motion:                              # the robot's measured twist, set by the test
    type: safety_test_signals
    params: {values: {twist: [0, 0, 0]}}
  odometry: {type: odometry, inputs: {twist: motion.twist}}
  tip_vel: {type: constant, params: {value: [0, 0]}}
  tip_setpoint: {type: integrator, params: {initial: [0, 0]}, inputs: {u: tip_vel.y}}
