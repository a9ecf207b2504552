"""Real devices only: the fLink FPGA (`flink`), the URG-04LX laser (`urg`), the joystick."""
