"""The driver's hardware backend: a BNO055 IMU and a PCA9685 PWM board (six ESCs) over I2C."""
