"""NXP PCA9685 16-channel 12-bit PWM driver, over I2C (register map: datasheet Rev. 4, section 7).

Set-up: sleep, PRE_SCALE for the ESC frame rate (writable only while asleep), wake with register
auto-increment, restart, totem-pole outputs. A channel is set with one 4-byte block write
(ON = 0, OFF = the pulse's count).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from services.driver.hardware.i2c import I2CBus
from services.driver.hardware.pwm import prescale_for

MODE1 = 0x00
MODE2 = 0x01
LED0_ON_L = 0x06
ALL_LED_ON_L = 0xFA
PRE_SCALE = 0xFE
# MODE1 bits
RESTART = 0x80
AI = 0x20  # register auto-increment
SLEEP = 0x10
ALLCALL = 0x01
# MODE2 bits
OUTDRV = 0x04  # totem pole
OSC_START_S = 0.0005  # oscillator start-up after SLEEP is cleared (datasheet 7.3.1.1)


class Pca9685:
    def __init__(self, bus: I2CBus, address: int = 0x40,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.bus = bus
        self.address = address
        self._sleep = sleep
        self.prescale: int | None = None

    def configure(self, frequency_hz: float) -> None:
        prescale = prescale_for(frequency_hz)
        self.bus.write_byte_data(self.address, MODE1, SLEEP | AI | ALLCALL)
        self.bus.write_byte_data(self.address, PRE_SCALE, prescale)
        self.bus.write_byte_data(self.address, MODE2, OUTDRV)
        self.bus.write_byte_data(self.address, MODE1, AI | ALLCALL)
        self._sleep(OSC_START_S)
        self.bus.write_byte_data(self.address, MODE1, RESTART | AI | ALLCALL)
        if self.bus.read_byte_data(self.address, PRE_SCALE) != prescale:
            raise OSError(f"PCA9685 at 0x{self.address:02x}: PRE_SCALE did not take")
        self.prescale = prescale

    def set_counts(self, channel: int, off_count: int) -> None:
        """ON at 0, OFF at `off_count` (0..4095)."""
        off = max(0, min(4095, int(off_count)))
        self.bus.write_i2c_block_data(self.address, LED0_ON_L + 4 * channel,
                                      [0, 0, off & 0xFF, off >> 8])

    def get_counts(self, channel: int) -> int:
        raw = self.bus.read_i2c_block_data(self.address, LED0_ON_L + 4 * channel, 4)
        return raw[2] | ((raw[3] & 0x0F) << 8)
