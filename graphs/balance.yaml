blockflow: 1
name: balance-ideal-base
description: >
  The rod's balancing loop alone (thesis 3.2, Fig. 27, 28) around an ideal base: the pendulum
  control (graphs/control/pendulum_control.yaml) commands a velocity the base follows in
  5 ms (a = (v_cmd - v) / 5 ms), the rod (pendulum_plant) stands on it, a Hall board with
  0.5 count noise reads it. No safety levels, no robot: ~10x faster than graphs/sim.yaml,
  for gain studies (`blockflow sweep`) and tests. Scenario: the thesis's tap (0.1 rad for
  0.24 s) at 1 s; from 4 s the tip drives 0.75 m in x (0.5 m/s, ramped over 0.5 s).
params:
  pendulum:                    # best simulation (3.2.2); first guess: f0 0.159 / 1.59, D 0.7
    tip: {f0: 0.91514, D: 1.0, kd_divisor: 1}
    angle: {f0: 3.18310, D: 1.0, kd_divisor: 20}
  disturbance: {start: 1s, duration: 0.24s, angle: [0.1, 0.0], mode: measured}
  path:
    vx: {times: [4, 4.5, 5.5, 6], values: [0, 0.5, 0.5, 0]}
  hall: {noise: 0.5, seed: 1}
domains: {control: {period: 1ms}}
run: {duration: 8s, clock: sim}
blocks:
  rod: {type: pendulum_plant, params: {disturbance: "${disturbance}"}, inputs: {accel: base_acc.y}}
  board:
    type: hall_sensor_sim
    params: {noise: "${hall.noise}", seed: "${hall.seed}"}
    inputs: {phi: rod.phi_sensed, present: rod.present}
  path: {type: trajectory, params: {vx: "${path.vx}"}}
  pendulum:
    type: subsystem
    file: control/pendulum_control.yaml
    params: {tip: "${pendulum.tip}", angle: "${pendulum.angle}", derivative_tau: 5ms}
    inputs: {counts: board.counts, base_pos: base_pose.y, base_vel: base_vel.y,
             tip_ref: path.tip_ref, w: path.w_ref}
  # the ideal base: a = (command - v) / 5 ms
  base_err: {type: sum, params: {signs: "+-"}, inputs: {u0: pendulum.velocity, u1: base_vel.y}}
  base_acc: {type: gain, params: {k: 200.0}, inputs: {u: base_err.y}}
  base_vel: {type: integrator, params: {initial: [0.0, 0.0]}, inputs: {u: base_acc.y}}
  base_pos: {type: integrator, params: {initial: [0.0, 0.0]}, inputs: {u: base_vel.y}}
  heading: {type: constant, params: {value: 0.0}}       # the ideal base does not turn
  base_pose: {type: mux, params: {sizes: [2, 1]}, inputs: {u0: base_pos.y, u1: heading.y}}
  scenario:
    type: scenario
    params:
      disturbance: "${disturbance}"
      phases: {rest: 0s, tap: 1s, square: 4s}   # the tip drives from 4 s
    inputs: {tip_ref: path.tip_ref, pose: base_pose.y, rod_tip: rod.tip, phi: rod.phi,
             fallen: rod.fallen}
