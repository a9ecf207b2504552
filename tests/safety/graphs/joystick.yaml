blockflow: 1
name: safety-joystick
description: the joystick block under levels/device.yaml (a device lost is Device_lost)
domains:
  control: {period: 1ms}
safety: ../levels/device.yaml
params:
  device: /dev/input/js0
blocks:
  joystick: {type: joystick, params: {device: "${device}", reconnect_interval: 0.02}}
