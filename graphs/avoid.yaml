blockflow: 1
name: avoid-sim
description: >
  Collision avoidance (thesis 4.4, Fig. 69) on the simulated OmniMoBot: an unchanged velocity
  command in {G} → {S'} (4-12) → safety_velocity_desired (4.4.1.3) → {G} → the drive control
  of graphs/drive.yaml (inverse Jacobi, joint controller, motor model, PWM) → robot_plant →
  encoders → direct Jacobi → odometry. The laser domain (170 ms) moves an emulated URG-04LX
  (SCIP 2.0 in memory, on simulated time) to the plant's true pose; collision_detection (4.4.1.1) picks the
  important points and transition_laser_data (Fig. 71) advances them in the control domain
  by the measured velocity (4-7, 4-8). The control side knows only the odometry.
params:
  world: ${file_dir}/worlds/fig66_box.yaml   # or ${file_dir}/worlds/fig67_corridor.yaml
  command:                     # twist in {G}: vx [m/s], vy [m/s], w [rad/s], ramped up
    times: [0s, 0.5s]
    vx: [0.0, 0.8]
    vy: [0.0, 0.0]
    w:  [0.0, 0.0]
  start: [0.0, 0.0, 3.141592653589793]  # x, y, phi_GL: heading pi, so the scanner (which
                               # looks along -x of {L}, phi_LS = pi) looks along +x of {G}
  law: proportional            # or braking (4-10)
  noise_mm: 0                  # range noise of the emulated scanner (the URG-04LX: +-10 mm)
  steer_form: exact
  gains: {kp_tilde: 51.02, kv: 100.0}
domains:
  control: {period: 1ms}
  laser:   {period: 170ms}
run: {duration: 14s}
record: [plant.pose, plant.twist, avoidance.velocity, avoidance.nearest, obstacles.count]
blocks:
  # ---- avoidance, control domain
  command:
    type: profile
    domain: control
    params:
      times: ${command.times}
      values: ["${command.vx}", "${command.vy}", "${command.w}"]
  command_s:
    type: to_scanner_frame
    domain: control
    params: {frame: G}
    inputs: {u: command.y, pose: odometry.pose}
  avoidance:
    type: safety_velocity_desired
    domain: control
    params: {law: "${law}"}
    inputs: {command: command_s.y, obstacles: obstacles.obstacles, count: obstacles.count,
             age: obstacles.age}
  safe_g:
    type: from_scanner_frame
    domain: control
    params: {frame: G}
    inputs: {u: avoidance.velocity, pose: odometry.pose}
  actual_s:                    # measured velocity in {S'} for (4-7, 4-8)
    type: to_scanner_frame
    domain: control
    params: {frame: L}
    inputs: {u: direct_jacobi.twist}
  obstacles:
    type: transition_laser_data
    domain: control
    inputs: {detected: detection.obstacles, detected_count: detection.count,
             velocity: actual_s.y}
  # ---- drive control and plant, control domain (as graphs/drive.yaml)
  inverse_jacobi:
    type: inverse_jacobi
    domain: control
    params: {frame: global, steer_form: "${steer_form}"}
    inputs: {twist: safe_g.y, phi_lr: joints.y1, phi_gl: odometry.phi_gl}
  joint_controller:
    type: joint_controller
    domain: control
    params: {kp_tilde: "${gains.kp_tilde}", kv: "${gains.kv}"}
    inputs: {qd_soll: inverse_jacobi.qd, q: offset.out, qd: encoder.qd}
  homing: {type: homing, domain: control, inputs: {tau: joint_controller.tau}}
  motor_model: {type: motor_model, domain: control, inputs: {tau: homing.tau_out, qd: encoder.qd}}
  pwm: {type: voltage_to_pwm, domain: control, inputs: {voltage: motor_model.voltage}}
  plant:
    type: robot_plant
    domain: control
    params: {initial_pose: "${start}"}
    inputs: {duty_a: pwm.duty_a, duty_b: pwm.duty_b}
  encoder: {type: encoder, domain: control, inputs: {counts: plant.counts}}
  offset: {type: offset, domain: control, inputs: {q: encoder.q}}
  joints: {type: demux, domain: control, params: {sizes: [3, 3]}, inputs: {u: offset.out}}
  direct_jacobi:
    type: direct_jacobi
    domain: control
    params: {method: lstsq, steer_form: "${steer_form}"}
    inputs: {qd: encoder.qd, phi_lr: steering_mid.y}
  steering_prev: {type: unit_delay, domain: control, params: {shape: [3]}, inputs: {u: joints.y1}}
  steering_sum: {type: sum, domain: control, inputs: {u0: joints.y1, u1: steering_prev.y}}
  steering_mid: {type: gain, domain: control, params: {k: 0.5}, inputs: {u: steering_sum.y}}
  odometry:
    type: odometry
    domain: control
    params: {initial_pose: "${start}"}
    inputs: {twist: direct_jacobi.twist}
  # ---- laser domain, 170 ms: the emulated scanner follows the plant's true pose
  pose_laser: {type: transition, domain: laser, inputs: {u: plant.pose}}
  laser:
    type: laser_scanner_sim
    domain: laser
    params: {world: "${world}", noise_mm: "${noise_mm}"}
    inputs: {pose: pose_laser.y}
  detection:
    type: collision_detection
    domain: laser
    inputs: {ranges: laser.ranges, angles: laser.angles}
