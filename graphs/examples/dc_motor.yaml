blockflow: 1
name: dc-motor-position
description: >
  A DC motor's angle under PID position control: the motor as a transfer function from its
  voltage to its angle, theta/V = K / (s ((J s + b)(L s + R) + K^2)), discretised by zoh for
  the 1 ms domain; a 0.5 rad setpoint step at 0.1 s; a noisy disturbance voltage at the motor's
  input; one tick of loop delay (the controller's output reaches the motor on the next tick).
  tests/test_dc_motor.py holds its response to python-control's closed loop of the same
  discretised system.
params:
  # motor (the University of Michigan's CTMS DC motor): J 0.01 kg m^2, b 0.1 N m s,
  # K 0.01 V s/rad = N m/A, R 1 ohm, L 0.5 H; den = [J L, J R + b L, b R + K^2, 0]
  motor: {num: [0.01], den: [0.005, 0.06, 0.1001, 0.0]}
  pid: {kp: 100.0, ki: 20.0, kd: 30.0, n: 20.0}
  step: {time: 0.1s, after: 0.5}
  disturbance: {std: 0.5, seed: 7}
domains:
  control: {period: 1ms}
run: {duration: 3s, clock: sim}
record: [setpoint.y, motor.y, pid.y, disturbance.y]
blocks:
  setpoint: {type: step, params: {time: "${step.time}", after: "${step.after}"}}
  disturbance:
    type: noise
    params: {std: "${disturbance.std}", seed: "${disturbance.seed}"}
  pid:
    type: pid
    params:
      form: parallel
      kp: ${pid.kp}
      ki: ${pid.ki}
      kd: ${pid.kd}
      n: ${pid.n}
      derivative: measurement
      lower: -100.0
      upper: 100.0
    inputs: {ref: setpoint.y, actual: motor.y}
  loop_delay: {type: unit_delay, inputs: {u: pid.y}}
  voltage: {type: sum, params: {signs: "++"}, inputs: {u0: loop_delay.y, u1: disturbance.y}}
  motor:
    type: transfer_function
    params: {num: "${motor.num}", den: "${motor.den}", method: zoh}
    inputs: {u: voltage.y}
