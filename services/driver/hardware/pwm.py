"""Normalised motor commands to ESC pulse widths and PCA9685 counts, and back. Pure."""

from __future__ import annotations

from services.driver.hardware.config import MotorChannel

PCA9685_OSC_HZ = 25_000_000.0  # internal oscillator (datasheet 7.3.5)
PCA9685_COUNTS = 4096  # 12-bit counter per PWM period


def prescale_for(frequency_hz: float) -> int:
    """PRE_SCALE register value: round(osc / (4096 f)) - 1, limited to 3..255 (datasheet 7.3.5)."""
    return max(3, min(255, round(PCA9685_OSC_HZ / (PCA9685_COUNTS * frequency_hz)) - 1))


def actual_frequency_hz(prescale: int) -> float:
    return PCA9685_OSC_HZ / (PCA9685_COUNTS * (prescale + 1))


def pulse_us(throttle_norm: float, motor: MotorChannel) -> float:
    """Pulse width for a normalised command (clamped to what the ESC can do)."""
    u = max(-1.0, min(1.0, motor.direction * float(throttle_norm)))
    if u >= 0:
        return motor.pwm_neutral_us + u * (motor.pwm_max_us - motor.pwm_neutral_us)
    return motor.pwm_neutral_us + u * (motor.pwm_neutral_us - motor.pwm_min_us)


def counts_for(pulse_width_us: float, prescale: int) -> int:
    """OFF count (with ON at 0) for a pulse width at the board's actual frequency."""
    period_us = 1e6 / actual_frequency_hz(prescale)
    return max(0, min(PCA9685_COUNTS - 1, round(pulse_width_us / period_us * PCA9685_COUNTS)))


def pulse_from_counts(counts: int, prescale: int) -> float:
    return counts / PCA9685_COUNTS * 1e6 / actual_frequency_hz(prescale)


def throttle_from_pulse(pulse_width_us: float, motor: MotorChannel) -> float:
    """The inverse of `pulse_us` (emulation: what the motor does with a pulse)."""
    if pulse_width_us >= motor.pwm_neutral_us:
        u = (pulse_width_us - motor.pwm_neutral_us) / (motor.pwm_max_us - motor.pwm_neutral_us)
    elif motor.pwm_neutral_us > motor.pwm_min_us:
        u = (pulse_width_us - motor.pwm_neutral_us) / (motor.pwm_neutral_us - motor.pwm_min_us)
    else:
        u = 0.0
    return max(-1.0, min(1.0, u)) * motor.direction
