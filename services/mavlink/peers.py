"""Which UDP sender the bridge listens to in `udpin` mode (the sender check).

Pure: time is an argument. pymavlink's `udpin` takes datagrams from any address and answers
them all, so any local program could fly the vehicle by sending to the bridge's port. The
bridge instead keeps to the first ground station's address until that address has been silent
for `release_s` (then the next one may take the port, announced). `udpout` mode needs no guard
here: its socket is connected to the ground station's address, so the kernel drops datagrams
from anyone else. MAVLink 2 signing (when a key is configured) is the check that holds against
a sender that can forge addresses.
"""

from __future__ import annotations

from dataclasses import dataclass

Address = tuple[str, int]


@dataclass
class PeerGuard:
    release_s: float
    peer: Address | None = None
    last_s: float = -1e9

    def accept(self, address: Address, now_s: float) -> tuple[bool, str | None]:
        """Whether a datagram from `address` is read, and a line to announce (a new peer)."""
        if address == self.peer:
            self.last_s = now_s
            return True, None
        if self.peer is not None and now_s - self.last_s <= self.release_s:
            return False, None
        before, self.peer, self.last_s = self.peer, address, now_s
        if before is None:
            return True, f"ground station at {address[0]}:{address[1]}"
        return True, (f"ground station at {address[0]}:{address[1]} (the one at "
                      f"{before[0]}:{before[1]} was silent)")
