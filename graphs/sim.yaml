blockflow: 1
name: omnimobot-sim
description: >
  The OmniMoBot balancing the rod, simulated (thesis 3.2 with the control system of 4.3.1,
  Fig. 57): the control system (graphs/control/control_system.yaml, the same file the robot
  graph graphs/omnimobot.yaml uses) on the simulated robot (robot_plant: six motors, exact
  caster constraints, encoder counters), the rod on it (pendulum_plant, driven by the base's
  true acceleration) and the Hall board (hall_sensor_sim, 12-bit counts with noise). A
  scripted trajectory takes the joystick's place. Under the safety levels (Fig. 61) the
  operator panel's script starts the software, resets the e-stop, the three steering axes
  are homed, approval lets the robot drive, and the rod put on at 3 s starts the balancing.
  Scenario, from there (all times below are the run's, balancing from 3 s): at rest, the
  rod is tapped 5 s later (8 s: 0.1 rad for 0.24 s, 3.2); 8 s later (11 s) the tip drives
  a square of 0.5 m/s segments in x and y while the robot turns at 0.5 rad/s; at rest
  again from 19 s; 20 s of balancing.

  The laser scanner (4.4): an emulated URG-04LX at the plant's true pose (SCIP 2.0 in
  memory, on simulated time, through the robot's own client) scans graphs/worlds/sim_world.yaml every 170 ms (the
  laser domain); the control system's avoidance limits the command (while balancing, the
  tip's) so that nothing comes nearer than r = 0.4 m; `clearance` reports the true minimum
  distance. The square passes the boxes within the avoidance's reach without needing it;
  to drive at one: --set laser.world=... (tests/test_sim_avoidance.py has such runs).

  The thesis's first-guess gains (3.2.1: 0.159 Hz / 1.59 Hz, D = 0.7, no kd divisor; a
  value given here merges into the control system's defaults, so say kd_divisor: 1):
    blockflow run graphs/sim.yaml --set 'pendulum.tip={f0: 0.159, D: 0.7, kd_divisor: 1}'
                                  --set 'pendulum.angle={f0: 1.59, D: 0.7, kd_divisor: 1}'
  At the robot's rate: --set rate=400Hz.
params:
  rate: 1ms                    # control period (the robot: 400Hz)
  pendulum:                    # best simulation (3.2.2): kp = 33.06, kd = 11.5; 400, 2
    tip: {f0: 0.91514, D: 1.0, kd_divisor: 1}
    angle: {f0: 3.18310, D: 1.0, kd_divisor: 20}
    derivative_tau: 5ms
    velocity_limit: null
    velocity_window: 0.1
    angle_offset: [0.0, 0.024]
  path:                        # the tip's velocity in {G} [m/s] and the rotation rate [rad/s]
    # 0.5 m/s segments of 2 s, ramped over 0.5 s: tip acceleration 1 m/s^2, the rod leans
    # ~0.1 rad (peaks 0.16). With 0.2 s ramps (2.5 m/s^2, 0.3 rad) the rod survives the
    # square without the turn but falls at a corner with it (the drive near its limits).
    vx: {times: [11, 11.5, 12.5, 13, 15, 15.5, 16.5, 17],      # 8 s into the balancing
         values: [0, 0.5, 0.5, 0, 0, -0.5, -0.5, 0]}
    vy: {times: [13, 13.5, 14.5, 15, 17, 17.5, 18.5, 19],
         values: [0, 0.5, 0.5, 0, 0, -0.5, -0.5, 0]}
    w: {times: [11, 11.5, 18.5, 19], values: [0, 0.5, 0.5, 0]}
  disturbance: {start: 8s, duration: 0.24s, angle: [0.1, 0.0], mode: measured}  # +5 s
  rod: {placed_at: 3s, removed_at: null}   # put on while driving: balancing starts (440)
  operator:                    # the operator's script (operator_panel): Fig. 61 up to driving
    - {at: 0.1s, command: Do_Init}          # Off -> Initializing -> Initialized
    - {at: 0.3s, set: {estop_ok: true}}     # e-stop reset: Power_on, homing of the 3 axes
    - {at: 2.5s, press: approval}           # Ready (at ~2.1 s) -> Drive_joystick
  hall: {noise: 0.5, seed: 1}  # [counts] std of the board's noise, and its seed
  steering: [1.676, 2.733, 5.5997]   # the plant's steering angles at start [rad]: 0.1
                               # below the homing sensors (each homed within 1 s at 0.2 rad/s)
  laser:                       # the URG-04LX, emulated (SCIP 2.0 in memory) in a world of boxes
    world: ${file_dir}/worlds/sim_world.yaml
    # [mm] range noise (the URG-04LX: +-10 mm), drawn once per scan (one scan per tick, so
    # repeatable with it too); 0: the reference run (tests/test_reference_run.py)
    noise_mm: 0
    seed: 1
  avoidance:                   # control_system.yaml's (more in control/avoidance.yaml)
    law: proportional          # (4-9)
    min_distance: 0.4          # r [m]
    max_velocity: 1.0          # V_max [m/s] of (4-9) (why not 2: control_system.yaml)
    # the scripted square mostly backs into the side the scanner does not see (+x of
    # {L}: it faces -x at heading 0, and the turn keeps it looking back); the robot's
    # default 0 would refuse that; null: no limit (the thesis)
    blind_speed: null
domains:
  control: {period: "${rate}", default: true}
  laser:                       # the scanner's time domain (4.4.2); not compiled, not even
    period: 170ms              # with --compile: its tick is the emulator and the SCIP driver
    compile: false             # in Python (1.1-1.4 ms compiled, 1.3 ms not), and compiling
                               # its detection kernels took ~10-20 s of a first compile's CPU
safety: ../safety/sim.yaml     # Fig. 61: the operator panel below walks it up to balancing
run: {duration: 23s, clock: sim}
record: [scenario.tip, scenario.tip_error, control.tip_ref, control.tip, rod.phi, control.phi,
         plant.pose, control.pose, control.twist_command]
plots:                         # blockflow run graphs/sim.yaml --plots DIR; blockflow plot
  tip:                         # Fig. 44/45: the tip's setpoint and the tip, x and y
    title: "rod tip in {G}: setpoint, from odometry and the measured angle (2-60), true"
    groups:
      - {title: x, setpoints: ["control.tip_ref[0]"], signals: ["control.tip[0]", "scenario.tip[0]"]}
      - {title: y, setpoints: ["control.tip_ref[1]"], signals: ["control.tip[1]", "scenario.tip[1]"]}
  velocity:                    # Fig. 46: the base's velocity, commanded and true
    title: "base velocity in {G}: the command to the robot control, the plant's true twist"
    groups:
      - {title: x, setpoints: ["control.twist_command[0]"], signals: ["plant.twist[0]"]}
      - {title: y, setpoints: ["control.twist_command[1]"], signals: ["plant.twist[1]"]}
  angles:                      # the rod: measured (the Hall board, turned into {G}) and true
    title: "rod angles in {G}: measured by the Hall board (its {L} angles turned, 2-15), true"
    groups:
      - {title: x, signals: ["control.pendulum.tilt.y[0]", "rod.phi[0]"]}
      - {title: y, signals: ["control.pendulum.tilt.y[1]", "rod.phi[1]"]}
  path:                        # the square in the room, with the laser's world
    title: "paths in the plane {G}: the base (true), the tip setpoint, the tip (true)"
    groups:
      - paths: [["plant.pose[0]", "plant.pose[1]"], ["control.tip_ref[0]", "control.tip_ref[1]"],
                ["scenario.tip[0]", "scenario.tip[1]"]]
        world: ${laser.world}
  duties:                      # the PWM duty cycles at the plant, after the safety gates
    title: "duty cycles at the motors (safety-gated)"
    groups:
      - {title: "drive motors (joints 0..2), duty_a: positive direction",
         signals: ["safety.duty_a[0]", "safety.duty_a[1]", "safety.duty_a[2]"]}
      - {title: "drive motors, duty_b: negative direction",
         signals: ["safety.duty_b[0]", "safety.duty_b[1]", "safety.duty_b[2]"]}
      - {title: "steering motors (joints 3..5), duty_a",
         signals: ["safety.duty_a[3]", "safety.duty_a[4]", "safety.duty_a[5]"]}
      - {title: "steering motors, duty_b",
         signals: ["safety.duty_b[3]", "safety.duty_b[4]", "safety.duty_b[5]"]}
blocks:
  # ---- in place of the joystick: the scripted trajectory -------------------------------
  trajectory:
    type: trajectory
    params: {vx: "${path.vx}", vy: "${path.vy}", w: "${path.w}"}
  command:                     # (vx, vy, w): what the joystick block's `velocity` gives
    type: mux
    params: {sizes: [2, 1]}
    inputs: {u0: trajectory.tip_vel, u1: trajectory.w_ref}

  # ---- the control system -----------------------------------------------------------------
  control:
    type: subsystem
    file: control/control_system.yaml
    # mode 0: the safety levels select balancing
    params: {mode: 0, pendulum: "${pendulum}", avoidance: "${avoidance}"}
    inputs: {counts: plant.counts, hall: board.counts, command: command.y,
             ranges: laser.ranges, angles: laser.angles}

  # ---- the simulated robot, rod and Hall board ----------------------------------------
  plant:
    type: robot_plant          # its duty cycles: gated by the safety system (safety/sim.yaml)
    params: {initial_steering: "${steering}"}
    inputs: {duty_a: control.duty_a, duty_b: control.duty_b, power: relay.power}
  rod:
    type: pendulum_plant
    params:
      disturbance: "${disturbance}"
      placed_at: "${rod.placed_at}"
      removed_at: "${rod.removed_at}"
    inputs: {accel: plant.accel}
  board:
    type: hall_sensor_sim
    params: {noise: "${hall.noise}", seed: "${hall.seed}"}
    inputs: {phi: rod_on_board.y, present: rod.present}
  rod_on_board:                # the board turns with the robot: it sees the rod in {L}
    type: rotate
    params: {sign: -1}
    inputs: {u: rod.phi_sensed, angle: plant.pose}

  # ---- the safety hardware and the operator ------------------------------------------------
  relay:                       # the watchdog relay: motor power only while the watchdog toggles
    type: watchdog_relay       # its watchdog input: the safety system's (safety/sim.yaml)
  buttons:                     # the operator's hand on the panel and keyboard (Fig. 61)
    type: operator_panel
    params:
      estop_ok: false          # the safety circuit is open when the robot is switched on
      script: "${operator}"

  # ---- the laser scanner, laser domain (170 ms): the emulated URG-04LX at the true pose --
  laser_pose: {type: transition, domain: laser, inputs: {u: plant.pose}}
  laser:
    type: laser_scanner_sim    # each tick scans at this tick's pose, delivered at the next
    domain: laser              # (170 ms old, as on the robot), on simulated time
    params: {world: "${laser.world}", noise_mm: "${laser.noise_mm}", seed: "${laser.seed}"}
    inputs: {pose: laser_pose.y}

  # ---- the run's figures -------------------------------------------------------------------
  clearance:                   # the true distance of the robot to the world's obstacles
    type: world_clearance
    params: {world: "${laser.world}", min_distance: 0.4}
    inputs: {pose: plant.pose}
  scenario:
    type: scenario
    params:
      disturbance: "${disturbance}"
      start: "${rod.placed_at}"
      # tip error figures per phase (see the description): at rest, the tap and its
      # recovery, the square (and the rest after it, to the end)
      phases: {rest: 0s, tap: 8s, square: 11s}   # (figures count from the start, 3 s)
    inputs: {tip_ref: control.tip_ref, pose: plant.pose, rod_tip: rod.tip, phi: rod.phi,
             fallen: rod.fallen, heading: control.pose}
