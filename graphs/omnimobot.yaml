blockflow: 1
name: omnimobot
description: >
  The real OmniMoBot (thesis 4.2, 4.3, Fig. 57) at 400 Hz (4.2.2) on the wall clock: the
  control system (graphs/control/control_system.yaml, the same file graphs/sim.yaml runs on
  the simulated robot) between the robot's I/O. This file differs from graphs/sim.yaml only
  in the I/O (fLink encoder counters, Hall ADC, digital inputs and outputs, PWM; the Xbox
  controller through the Linux joystick API as the command; the URG-04LX on /dev/ttyPSC1),
  the clock, the rate and the gains (the robot's, 4.5; tests/test_omnimobot.py checks it).
  The safety levels (safety/levels.yaml, Fig. 61) gate the PWM, toggle the watchdog (the
  relay cuts the motor power while it does not toggle) and drive the LEDs: after Do_Init
  (keyboard or --safety-socket) the e-stop reset powers the motors, the steering axes are
  homed on their homing sensors, approval lets the joystick drive, a rod put on starts
  the balancing; an e-stop drop zeroes the PWM in the same tick.

  Channel numbers are assumptions (the thesis does not list the FPGA's; check them on the
  robot): PWM A/B of motor k on 2k/2k+1, encoders 0..5 (drive 1..3, steering 1..3), Hall
  S1..S4 on ADC IN0..IN3, digital inputs e-stop OK 0, approval 1, emergency reset 2,
  homing sensors 6, 7, 8; digital outputs watchdog 3, emergency LED 4, power LED 5.

  Without the robot: blockflow emulate flink /tmp/flink0.img (the register image), and
  blockflow emulate urg (prints its pty; --tcp 0 prints host:port), then
    blockflow run graphs/omnimobot.yaml --set flink=/tmp/flink0.img --set laser.port=PTY
      --set joystick.required=false --safety-socket /tmp/omnimobot.sock
  (tests/io/test_flink_omnimobot.py plays the hardware and the operator that way).
params:
  rate: 2.5ms                  # control period: 400 Hz, the most the MPC5200 managed (4.2.2)
  gains: {kp_tilde: 51.02, kv: 100.0}   # the joint controller at 400 Hz (4.5: f0 11.368 Hz, D 0.7)
  pendulum:                    # the robot's rod gains at 400 Hz (4.5), kp and kd as the thesis
    # tip: f0 0.196 Hz, D 0.7, kd / sqrt(5); angle: f0 1.194 Hz, D 0.7, kd / 2 (2-35, 2-37)
    tip: {f0: 0.196, D: 0.7, kd_divisor: 2.23607, kp: 1.5125, kd: 0.77}
    angle: {f0: 1.194, D: 0.7, kd_divisor: 2.0, kp: 56.25, kd: 5.25}
    derivative_tau: 5ms
    velocity_limit: null
    velocity_window: 0.1
    angle_offset: [0.0, 0.024]
  avoidance:                   # control_system.yaml's (more in control/avoidance.yaml)
    law: proportional          # (4-9)
    min_distance: 0.4          # r [m]
    max_velocity: 1.0          # V_max [m/s] of (4-9) (why not 2: control_system.yaml)
    blind_speed: 0.0           # [m/s] towards the side the scanner does not see: never
  # ---- the robot's I/O ----
  flink: /dev/flink0           # fLink device (a register image file: the emulator)
  pwm_frequency: 20000         # [Hz], at least twice the control rate (Appendix D)
  joystick: {device: /dev/input/js0, required: true}   # required: false waits for it
  laser: {port: /dev/ttyPSC1}  # the URG-04LX on RS-232 (Appendix D); host:port for TCP
domains:
  control: {period: "${rate}", default: true, priority: 80}   # SCHED_FIFO 80 (needs the right)
  laser:                       # the scanner's time domain (4.4.2); not compiled, not even
    period: 170ms              # with --compile: its tick is the URG driver in Python (see
    compile: false             # graphs/sim.yaml)
safety: ../safety/levels.yaml  # Fig. 61, bound to the blocks below
run: {duration: 3600s, clock: wall}
blocks:
  # ---- the command: the Xbox controller -------------------------------------------------
  joystick:                    # velocity (vx, vy, w) in {G}: stick forward +x, left +y
    type: joystick
    params: {device: "${joystick.device}", required: "${joystick.required}"}

  # ---- the control system -----------------------------------------------------------------
  control:
    type: subsystem
    file: control/control_system.yaml
    # mode 0: the safety levels select balancing
    params: {mode: 0, gains: "${gains}", pendulum: "${pendulum}", avoidance: "${avoidance}"}
    inputs: {counts: encoders.counts, hall: hall_board.counts, command: joystick.velocity,
             ranges: laser.ranges, angles: laser.angles}

  # ---- hardware in (fLink; sources stamp the tick time at which they read) ---------------
  encoders:                    # drive 1..3, steering 1..3
    type: flink_counter
    params: {device: "${flink}", channels: [0, 1, 2, 3, 4, 5]}
  hall_board:                  # the Hall board's ADC128S102, S1..S4 on IN0..IN3 (Appendix D IV)
    type: hall_adc
    params: {device: "${flink}", channels: [0, 1, 2, 3]}
  buttons:                     # the safety circuit and the operator's buttons (safety inputs)
    type: flink_din
    params: {device: "${flink}", channels: {estop_ok: 0, approval: 1, emergency_reset: 2}}
  homing_sensors:              # one per steering axis (4.3.1.2; safety inputs)
    type: flink_din
    params: {device: "${flink}", channels: {steering_1: 6, steering_2: 7, steering_3: 8}}

  # ---- hardware out: every input here is driven by the safety system ------------------------
  motors:                      # duty cycles: the control system's where the level leaves them
    type: flink_pwm
    params: {device: "${flink}", frequency: "${pwm_frequency}",
             channels_a: [0, 2, 4, 6, 8, 10], channels_b: [1, 3, 5, 7, 9, 11]}
    inputs: {duty_a: control.duty_a, duty_b: control.duty_b}
  lamps:                       # the watchdog (toggled) and the LEDs: set by the levels only
    type: flink_dout
    params: {device: "${flink}", channels: {watchdog: 3, led_emergency: 4, led_power: 5}}

  # ---- the laser scanner, laser domain (170 ms): the URG-04LX over SCIP 2.0 ---------------
  laser:
    type: laser_scanner
    domain: laser
    params: {port: "${laser.port}"}
