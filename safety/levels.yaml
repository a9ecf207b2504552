# The OmniMoBot's safety levels (thesis 4.3.2, Fig. 61; ../shared/reference/OMNIMOBOT.md).
#
# `blockflow safety safety/levels.yaml` prints the table, `--format dot` the level graph.
# Bound to the real robot (graphs/omnimobot.yaml): `safety: ../safety/levels.yaml`; the
# simulated robot uses safety/sim.yaml, which extends this file with other bindings. The
# graph provides the blocks named here (inputs' sources, outputs' targets, entry actions):
#   buttons          estop_ok, emergency_reset, approval (flink_din; operator_panel in sim)
#   homing_sensors   steering_1, steering_2, steering_3 (flink_din)
#   motors           duty_a, duty_b inputs (flink_pwm)
#   lamps            watchdog, led_emergency, led_power inputs (flink_dout)
#   control          the control system (graphs/control/control_system.yaml): its output
#                    rod_present and, under `blocks:` below, the entry actions' blocks
#
# Reading of Fig. 61 (its columns did not survive text extraction cleanly):
# - watchdog toggles in every level but Off, LowEmergency, Emergency, ControlStopping;
# - emergency LED on in LowEmergency and Emergency; power LED from Power_on upwards;
# - duty cycles left to the control graph in Power_on, the homing levels, the two driving
#   levels and Braking;
# - e-stop OK is checked (must be true) from Power_on upwards: before homing its failure
#   leads to LowEmergency, after homing to Emergency; emergency reset is checked in
#   Emergency, approval in Ready.
# Events a person may raise from the keyboard or the command socket are `operator: true`.
#
# The e-stop always wins (issue 10): every powered level `requires: {estop_ok: true}` (the
# `powered:` rule below makes that a validation error to forget), so no event, whatever
# raised it (input, timeout, script, socket, keyboard), enters one with the e-stop open,
# and the e-stop check of the level is looked at before any event. An emergency level is
# left towards a powered level only with the e-stop closed (Emergency_reset -> Ready); the
# way down (Do_Control_stop -> ControlStopping -> Off: watchdog and motors off) stays open
# with the e-stop pressed, as in the original.
#
# Where these levels differ from the robot's own EEROS safety system (omnimobot2,
# OmniSafetyProperties.cpp) and Fig. 61, decided (issue 10, point 8):
# 1. Balancing starts as soon as the rod is present (Drive_joystick: rod_present ->
#    Rod_present). The original also needs its approval-pendulum button (approvalPendulum &&
#    e-stop && stick connected). KEPT, although the original is clear: graphs/sim.yaml's
#    reference run (tests/test_reference_run.py) starts balancing on the rod alone and has
#    no pendulum button; following the original changes that run. For the lead: the
#    original's rule is one line here, `Rod_present: {to: Drive_joystick_Pendulum, requires:
#    {approval: true}}` (a transition's own guard; the panel's approval button, pressed in
#    sim.yaml's script when the rod is put on).
# 2. The rod lost while balancing: the original switches the command to zero and brakes
#    until every wheel is below 5 mm/s, then stops the axes and goes to Ready. FOLLOWED:
#    Rod_removed -> Braking (duties left to the joint controller, the rod control's command
#    is zero without the rod, the setpoint reset to where the rod was lost), `standstill`
#    (|vx|, |vy| < 5 mm/s, |w| < 0.005 rad/s, as the original's test of the wheel Jacobian's
#    output) -> Stopped -> Ready with the motors off. Added: not standing after 2 s ->
#    Braking_failed -> Emergency (the original would brake for ever). On the simulated robot
#    at 0.49 m/s: a standstill after 0.105 s, 8.8 mm stopping distance
#    (tests/test_sim_safety.py).
# 3. LowEmergency: the original goes on to ControlStopping and Off by itself (its level
#    action raises doControlStop). FOLLOWED: a 0 s timeout raises Do_Control_stop; the
#    transition LowEmergency -> Initialized on Emergency_reset is gone (after a fault
#    before homing the software starts again from Off: Do_Init).
# 4. Transitions Fig. 61 lacks, KEPT: Do_Control_stop from Power_on, the homing levels, both
#    driving levels and Braking (the original only from Ready and the emergencies): they
#    lead only down, to a level with watchdog and motors off, so an operator can stop the
#    control system from any powered level without the e-stop; Fault from Initializing and
#    Initialized to LowEmergency: they toggle the watchdog, and every level that does must
#    take the fault (the original has no fault event: an exception ended its program).
# 5. Ready has duty 0 where Fig. 61 and the original say "leave" (the joint controller
#    holding the robot). KEPT: Ready is the level every stop returns to and waits for the
#    approval with the motors off; "leave" there changes the reference run's duty cycles
#    between homing and the approval. For the lead: `duty_a: leave, duty_b: leave` in Ready.
# 6. Also different, KEPT for the reference run: the original's Power_on holds the duties at
#    0 and the power LED off (its homing control starts in Homing_Rad1); here the homing
#    controller drives from Power_on (the homing switch and joint controller entry actions).
# 7. Axis 5's offset is latched on the transition Homing_Rad3 -> Ready (as the original, in
#    its homingRad3 action), not in Ready's entry: Ready is entered again after driving, an
#    emergency and braking, and must not latch the steering where it happens to stand.
#
# Liveness (`fault:`): 3 overruns in a row, 10 deadlines missed in one gap (25 ms at 400 Hz,
# beyond the watchdog relay's 20 ms: the power is cut anyway, the level follows), a domain
# without a tick for 40 of its periods, a device gone (fLink file, joystick), a non-finite
# signal or an exception in a block: Fault.
safety: 1
name: omnimobot
description: OmniMoBot safety levels, after Fig. 61 of the thesis
domain: control
start: Off
fault: {event: Fault, overruns: 3, missed: 10, stall_periods: 40}
powered:                 # a level in which one of these is not held at 0 drives the motors ...
  outputs: [duty_a, duty_b, power_led]
  requires: {estop_ok: true}   # ... so it is entered, and stays, only with the e-stop closed

inputs:
  estop_ok:        {source: buttons.estop_ok, description: safety circuit released (true after its reset button)}
  emergency_reset: {source: buttons.emergency_reset, description: emergency reset button}
  approval:        {source: buttons.approval, description: approval button}
  homing_sensor_1: {source: homing_sensors.steering_1, description: steering 1 at 1.776 rad}
  homing_sensor_2: {source: homing_sensors.steering_2, description: steering 2 at 2.833 rad}
  homing_sensor_3: {source: homing_sensors.steering_3, description: steering 3 at 5.6997 rad}
  rod_present:     {source: control.rod_present, description: Hall sensor sum above 8400 counts}
  rod_angle_ok:    {source: control.angle_ok, description: every Hall sensor within its limit (4.3.1.1)}
  standstill:      {source: control.twist_g, below: [0.005, 0.005, 0.005],
                    description: "|vx|, |vy| < 5 mm/s and |w| < 0.005 rad/s (the original's test)"}

outputs:
  watchdog:      {target: lamps.watchdog, description: must toggle or the relay cuts motor power}
  duty_a:        {target: motors.duty_a, description: "PWM duty cycles, positive direction"}
  duty_b:        {target: motors.duty_b, description: "PWM duty cycles, negative direction"}
  emergency_led: {target: lamps.led_emergency, description: a fault is present}
  power_led:     {target: lamps.led_power, description: the motors are powered}

blocks:            # the entry actions' blocks: short name -> the graph's block
  offset: control.robot_control.offset                     # latch(axis, position)
  homing: control.robot_control.homing                     # select(axis), release, pass_all
  joint_controller: control.robot_control.joint_controller # reset: setpoint := q
  homing_switch: control.robot_control.homing_switch       # 0 drive command, 1 homing rates
  mode: control.drive_mode                                 # 0 joystick, 1 pendulum control
  tip_setpoint: control.tip_setpoint                       # reset: the tip setpoint := (0, 0)
  odometry: control.odometry                               # set_pose(x, y, phi; null: kept)
  rod_control: control.pendulum.control                    # reset: PDs and integrator restart

events:
  Do_Init:               {operator: true, description: start the software}
  Init_done:             {description: software started}
  Estop_released:        {description: the safety circuit was reset (e-stop OK became true)}
  Start_homing:          {description: power is on; home the steering axes}
  Homing_Rad1_done:      {description: homing sensor of steering 1 tripped}
  Homing_Rad2_done:      {description: homing sensor of steering 2 tripped}
  Homing_Rad3_done:      {description: homing sensor of steering 3 tripped}
  Homing_failed:         {description: a homing sensor did not trip in time}
  Do_LowEmergency:       {description: e-stop before homing}
  Do_Emergency:          {description: e-stop after homing}
  Emergency_reset:       {operator: true, description: emergency reset button}
  Approval:              {operator: true, description: approval button}
  Rod_present:           {description: a rod stands on the robot}
  Rod_removed:           {description: "the rod is gone: removed, or leaning beyond what can be balanced"}
  Stopped:               {description: "the robot stands (below 5 mm/s) after braking"}
  Braking_failed:        {description: the robot did not come to a standstill in time}
  Do_Ready:              {operator: true, description: stop driving}
  Do_Control_stop:       {operator: true, description: stop the control system}
  Control_Stopping_done: {description: control system stopped}
  Do_Off:                {operator: true, description: switch off (no control running)}
  Fault:                 {description: "a fault: overruns, missed ticks, a stalled domain, a device gone, a non-finite signal, an exception in a block"}

levels:
  Off:
    number: 100
    description: switched off
    inputs: {estop_ok: ignore, emergency_reset: ignore, approval: ignore, homing_sensor_1: ignore,
             homing_sensor_2: ignore, homing_sensor_3: ignore, rod_present: ignore,
             rod_angle_ok: ignore, standstill: ignore}
    outputs: {watchdog: 0, duty_a: 0, duty_b: 0, emergency_led: 0, power_led: 0}
    events: {Do_Init: Initializing}

  Initializing:
    number: 110
    description: software starting (transient, upwards)
    inputs: {estop_ok: ignore, emergency_reset: ignore, approval: ignore, homing_sensor_1: ignore,
             homing_sensor_2: ignore, homing_sensor_3: ignore, rod_present: ignore,
             rod_angle_ok: ignore, standstill: ignore}
    outputs: {watchdog: toggle, duty_a: 0, duty_b: 0, emergency_led: 0, power_led: 0}
    events: {Init_done: Initialized, Fault: LowEmergency}
    timeout: {after: 10ms, event: Init_done}

  Initialized:
    number: 200
    description: ready, position not initialised, no power, waiting for the e-stop reset
    inputs:
      estop_ok: {check: false, event: Estop_released}
      emergency_reset: ignore
      approval: ignore
      homing_sensor_1: ignore
      homing_sensor_2: ignore
      homing_sensor_3: ignore
      rod_present: ignore
      rod_angle_ok: ignore
      standstill: ignore
    outputs: {watchdog: toggle, duty_a: 0, duty_b: 0, emergency_led: 0, power_led: 0}
    events: {Estop_released: Power_on, Do_Off: Off, Fault: LowEmergency}

  LowEmergency:                  # decision 3: on by itself to ControlStopping and Off, as the
    number: 210                  # original (its level action raises doControlStop at once);
    description: fault before homing (transient, downwards to Off)   # no reset from here
    inputs:
      estop_ok: ignore
      emergency_reset: ignore
      approval: ignore
      homing_sensor_1: ignore
      homing_sensor_2: ignore
      homing_sensor_3: ignore
      rod_present: ignore
      rod_angle_ok: ignore
      standstill: ignore
    outputs: {watchdog: 0, duty_a: 0, duty_b: 0, emergency_led: 1, power_led: 0}
    events: {Do_Control_stop: ControlStopping}
    timeout: {after: 0s, event: Do_Control_stop}     # the next tick

  Power_on:
    number: 220
    description: power on, control task and homing start
    requires: {estop_ok: true}
    inputs:
      estop_ok: {check: true, event: Do_LowEmergency}
      emergency_reset: ignore
      approval: ignore
      homing_sensor_1: ignore
      homing_sensor_2: ignore
      homing_sensor_3: ignore
      rod_present: ignore
      rod_angle_ok: ignore
      standstill: ignore
    outputs: {watchdog: toggle, duty_a: leave, duty_b: leave, emergency_led: 0, power_led: 1}
    events: {Start_homing: Homing_Rad1, Do_LowEmergency: LowEmergency,
             Do_Control_stop: ControlStopping, Fault: LowEmergency}
    entry: [homing.release, homing_switch.select: 1, joint_controller.reset]
    timeout: {after: 100ms, event: Start_homing}

  Homing_Rad1:
    number: 300
    description: offset of steering 1 being found
    requires: {estop_ok: true}
    inputs:
      estop_ok: {check: true, event: Do_LowEmergency}
      emergency_reset: ignore
      approval: ignore
      homing_sensor_1: {check: false, event: Homing_Rad1_done}
      homing_sensor_2: ignore
      homing_sensor_3: ignore
      rod_present: ignore
      rod_angle_ok: ignore
      standstill: ignore
    outputs: {watchdog: toggle, duty_a: leave, duty_b: leave, emergency_led: 0, power_led: 1}
    events: {Homing_Rad1_done: Homing_Rad2, Homing_failed: LowEmergency,
             Do_LowEmergency: LowEmergency, Do_Control_stop: ControlStopping, Fault: LowEmergency}
    entry:
      - offset.latch: {axis: 3, position: 0.0}   # position of axis 3 := 0 (4.3.1.2)
      - joint_controller.reset
      - homing.select: 3
    timeout: {after: 40s, event: Homing_failed}

  Homing_Rad2:
    number: 310
    description: offset of steering 2 being found
    requires: {estop_ok: true}
    inputs:
      estop_ok: {check: true, event: Do_LowEmergency}
      emergency_reset: ignore
      approval: ignore
      homing_sensor_1: ignore
      homing_sensor_2: {check: false, event: Homing_Rad2_done}
      homing_sensor_3: ignore
      rod_present: ignore
      rod_angle_ok: ignore
      standstill: ignore
    outputs: {watchdog: toggle, duty_a: leave, duty_b: leave, emergency_led: 0, power_led: 1}
    events: {Homing_Rad2_done: Homing_Rad3, Homing_failed: LowEmergency,
             Do_LowEmergency: LowEmergency, Do_Control_stop: ControlStopping, Fault: LowEmergency}
    entry:
      - offset.latch: 3                          # := its sensor position, 1.776 rad
      - offset.latch: {axis: 4, position: 0.0}
      - joint_controller.reset
      - homing.select: 4
    timeout: {after: 40s, event: Homing_failed}

  Homing_Rad3:
    number: 320
    description: offset of steering 3 being found
    requires: {estop_ok: true}
    inputs:
      estop_ok: {check: true, event: Do_LowEmergency}
      emergency_reset: ignore
      approval: ignore
      homing_sensor_1: ignore
      homing_sensor_2: ignore
      homing_sensor_3: {check: false, event: Homing_Rad3_done}
      rod_present: ignore
      rod_angle_ok: ignore
      standstill: ignore
    outputs: {watchdog: toggle, duty_a: leave, duty_b: leave, emergency_led: 0, power_led: 1}
    events:
      Homing_Rad3_done:            # axis 5 homed: its offset latched on this transition only
        to: Ready                  # (the original in homingRad3; Ready is entered again later)
        entry: [offset.latch: 5, homing.pass_all]      # 5.6997 rad; every axis's torque passes
      Homing_failed: LowEmergency
      Do_LowEmergency: LowEmergency
      Do_Control_stop: ControlStopping
      Fault: LowEmergency
    entry:
      - offset.latch: 4                          # 2.833 rad
      - offset.latch: {axis: 5, position: 0.0}
      - joint_controller.reset
      - homing.select: 5
    timeout: {after: 40s, event: Homing_failed}

  Emergency:
    number: 400
    description: fault after homing
    inputs:
      estop_ok: ignore
      emergency_reset: {check: false, event: Emergency_reset}
      approval: ignore
      homing_sensor_1: ignore
      homing_sensor_2: ignore
      homing_sensor_3: ignore
      rod_present: ignore
      rod_angle_ok: ignore
      standstill: ignore
    outputs: {watchdog: 0, duty_a: 0, duty_b: 0, emergency_led: 1, power_led: 0}
    events: {Emergency_reset: Ready, Do_Control_stop: ControlStopping}

  Ready:
    number: 410
    description: robot ready (homed), motors off, waiting for approval
    requires: {estop_ok: true}
    inputs:
      estop_ok: {check: true, event: Do_Emergency}
      emergency_reset: ignore
      approval: {check: false, event: Approval}
      homing_sensor_1: ignore
      homing_sensor_2: ignore
      homing_sensor_3: ignore
      rod_present: ignore
      rod_angle_ok: ignore
      standstill: ignore
    outputs: {watchdog: toggle, duty_a: 0, duty_b: 0, emergency_led: 0, power_led: 1}
    events: {Approval: Drive_joystick, Do_Emergency: Emergency, Do_Control_stop: ControlStopping,
             Fault: Emergency}
    entry:                       # (entered again from driving and Emergency: no latch here)
      - homing_switch.select: 0
      - mode.select: 0                           # no balancing

  Drive_joystick:
    number: 420
    description: driving with the joystick
    requires: {estop_ok: true}
    inputs:
      estop_ok: {check: true, event: Do_Emergency}
      emergency_reset: ignore
      approval: ignore
      homing_sensor_1: ignore
      homing_sensor_2: ignore
      homing_sensor_3: ignore
      rod_present: {check: false, event: Rod_present}
      rod_angle_ok: ignore
      standstill: ignore
    outputs: {watchdog: toggle, duty_a: leave, duty_b: leave, emergency_led: 0, power_led: 1}
    events: {Rod_present: Drive_joystick_Pendulum, Do_Ready: Ready, Do_Emergency: Emergency,
             Do_Control_stop: ControlStopping, Fault: Emergency}
    entry: [mode.select: 0, joint_controller.reset]   # bumpless: setpoint := q

  Drive_joystick_Pendulum:
    number: 440
    description: driving with the joystick and balancing the rod
    requires: {estop_ok: true}
    inputs:
      estop_ok: {check: true, event: Do_Emergency}
      emergency_reset: ignore
      approval: ignore
      homing_sensor_1: ignore
      homing_sensor_2: ignore
      homing_sensor_3: ignore
      rod_present: {check: true, event: Rod_removed}
      rod_angle_ok: {check: true, event: Rod_removed}   # leaning too far: lost
      standstill: ignore
    outputs: {watchdog: toggle, duty_a: leave, duty_b: leave, emergency_led: 0, power_led: 1}
    events: {Rod_removed: Braking, Do_Ready: Ready, Do_Emergency: Emergency,
             Do_Control_stop: ControlStopping, Fault: Emergency}
    entry:                       # balance where the robot stands: {G}'s origin moves there
      - mode.select: 1
      - tip_setpoint.reset                       # tip setpoint := (0, 0) ...
      - odometry.set_pose: {x: 0.0, y: 0.0, phi: null}  # ... where the base is; heading kept
      - rod_control.reset                        # the PDs start from this tick's errors

  Braking:                       # decision 2: the original brakes before it cuts the motors
    number: 450
    description: "the rod lost while balancing: braking to a standstill, then Ready"
    requires: {estop_ok: true}
    inputs:
      estop_ok: {check: true, event: Do_Emergency}
      emergency_reset: ignore
      approval: ignore
      homing_sensor_1: ignore
      homing_sensor_2: ignore
      homing_sensor_3: ignore
      rod_present: ignore
      rod_angle_ok: ignore
      standstill: {check: false, event: Stopped}     # below 5 mm/s: Ready, motors off
    # the drive mode stays balancing: without the rod (or beyond the sensors' limits) the
    # pendulum control's command is zero (control/pendulum_control.yaml), so the joint
    # controller brakes the wheels, as the original's swSafetystopOn; duties left to it
    outputs: {watchdog: toggle, duty_a: leave, duty_b: leave, emergency_led: 0, power_led: 1}
    events: {Stopped: Ready, Braking_failed: Emergency, Do_Emergency: Emergency,
             Do_Control_stop: ControlStopping, Fault: Emergency}
    timeout: {after: 2s, event: Braking_failed}     # not standing after 2 s: motors off
    entry: [joint_controller.reset]   # setpoint := q: brake where the rod was lost (the
                                      # setpoint may have run away from the robot)

  ControlStopping:
    number: 500
    description: control system stopping (transient, downwards)
    inputs: {estop_ok: ignore, emergency_reset: ignore, approval: ignore, homing_sensor_1: ignore,
             homing_sensor_2: ignore, homing_sensor_3: ignore, rod_present: ignore,
             rod_angle_ok: ignore, standstill: ignore}
    outputs: {watchdog: 0, duty_a: 0, duty_b: 0, emergency_led: 0, power_led: 0}
    events: {Control_Stopping_done: Off}
    timeout: {after: 100ms, event: Control_Stopping_done}
