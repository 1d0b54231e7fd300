"""The I2C bus the device drivers use: the few SMBus calls they need, behind a Protocol.

On the SBC it is smbus2.SMBus (the `vehicle` extra); in the tests an emulated bus
(lab/emulation/hardware.py). Errors are OSError (EIO, EREMOTEIO, ETIMEDOUT...), as
the Linux i2c-dev driver reports them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol


class I2CBus(Protocol):
    def read_byte_data(self, i2c_addr: int, register: int) -> int: ...

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None: ...

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]: ...

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: list[int]) -> None: ...

    def close(self) -> None: ...


def device_path(bus_number: int) -> Path:
    return Path(f"/dev/i2c-{bus_number}")


def open_bus(bus_number: int) -> I2CBus:
    """smbus2 on /dev/i2c-N; a missing device node is a one-line FileNotFoundError."""
    path = device_path(bus_number)
    if not path.exists():
        raise FileNotFoundError(
            f"{path} not found: enable I2C (raspi-config, or dtparam=i2c_arm=on) and check "
            "[hardware] i2c_bus in the vehicle file")
    from smbus2 import SMBus  # the `vehicle` extra; missing -> one line from the CLI

    return SMBus(bus_number)
