blockflow: 1
name: avoid-point-sim
description: >
  Collision avoidance with the laser scanner (thesis 4.4, Fig. 69) on a kinematic point
  robot: an unchanged velocity command in {G} → {S'} (4-12) → safety_velocity_desired
  (4.4.1.3) → {G} → the robot (pose = ∫ velocity). The laser domain (170 ms) moves an
  emulated URG-04LX (SCIP 2.0 in memory, through the same client as the real unit) to the
  robot's pose, and collision_detection (4.4.1.1) picks the important points;
  transition_laser_data (Fig. 71) carries them to the control domain (400 Hz) and advances
  them by the robot's motion (4-7, 4-8). The robot is a point that follows the command
  exactly (no wheels, no plant dynamics).
params:
  world: ${file_dir}/worlds/fig66_box.yaml   # or ${file_dir}/worlds/fig67_corridor.yaml
  command: [0.8, 0.0, 0.0]     # vx [m/s], vy [m/s], w [rad/s] in {G}
  start: [0.0, 0.0, 3.141592653589793]  # x, y, phi_GL: heading pi, so the scanner (which
                               # looks along -x of {L}, phi_LS = pi) looks along +x of {G}
  law: proportional            # or braking (4-10)
  noise_mm: 0                  # range noise of the emulated scanner (the URG-04LX: +-10 mm)
domains:
  control: {period: 2.5ms}
  laser:   {period: 170ms}
run: {duration: 10s}
record: [robot.y, velocity_g.y, avoidance.nearest, obstacles.count, obstacles.age]
blocks:
  # ---- control domain, 400 Hz
  command: {type: constant, domain: control, params: {value: "${command}"}}
  command_s:
    type: to_scanner_frame
    domain: control
    params: {frame: G}
    inputs: {u: command.y, pose: robot.y}
  avoidance:
    type: safety_velocity_desired
    domain: control
    params: {law: "${law}"}
    inputs: {command: command_s.y, obstacles: obstacles.obstacles, count: obstacles.count,
             age: obstacles.age}
  velocity_g:
    type: from_scanner_frame
    domain: control
    params: {frame: G}
    inputs: {u: avoidance.velocity, pose: robot.y}
  robot:                       # the point robot: pose += velocity dt
    type: integrator
    domain: control
    params: {initial: "${start}"}
    inputs: {u: velocity_g.y}
  actual_s:                    # the velocity of the last tick, in {S'}, for (4-7, 4-8)
    type: unit_delay
    domain: control
    params: {shape: 3}
    inputs: {u: avoidance.velocity}
  obstacles:
    type: transition_laser_data
    domain: control
    inputs: {detected: detection.obstacles, detected_count: detection.count,
             velocity: actual_s.y}
  # ---- laser domain, 170 ms
  pose_laser: {type: transition, domain: laser, inputs: {u: robot.y}}
  laser:
    type: laser_scanner_sim
    domain: laser
    params: {world: "${world}", noise_mm: "${noise_mm}"}
    inputs: {pose: pose_laser.y}
  detection:
    type: collision_detection
    domain: laser
    inputs: {ranges: laser.ranges, angles: laser.angles}
