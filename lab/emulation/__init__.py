"""Emulated devices for tests: the I2C IMU and PWM boards, a virtual joystick."""
