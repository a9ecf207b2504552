# safety/sim.yaml for the test graphs, whose control blocks are not in a subsystem.
safety: 1
extends: ../../../safety/sim.yaml
name: omnimobot-sim-flat
inputs:
  rod_present: {source: pendulum.rod_present}
  rod_angle_ok: {source: pendulum.angle_ok}
  standstill: {source: odometry.twist_g}
blocks:
  offset: offset
  homing: homing
  joint_controller: joint_controller
  homing_switch: homing_switch
  mode: mode
  tip_setpoint: tip_setpoint
  odometry: odometry
  rod_control: pendulum
