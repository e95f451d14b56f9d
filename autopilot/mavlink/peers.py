"""Where the vehicle's telemetry goes: the configured ground stations, always, and the senders
it has heard from (a ground station that dials in), learned, at most ``MAX_LEARNED`` of them
and each forgotten after ``EXPIRE_S`` of silence, as ArduPilot's small routing table
(MAVLink_routing.cpp): 10,000 spoofed senders cannot make the vehicle send telemetry to
10,000 addresses. Full table: the learned peer heard longest ago makes room."""
from __future__ import annotations

MAX_LEARNED = 16
EXPIRE_S = 30.0


class PeerTable:
    def __init__(self, configured=(), max_learned: int = MAX_LEARNED,
                 expire_s: float = EXPIRE_S):
        self.configured = list(dict.fromkeys(configured))
        self.max_learned = max_learned
        self.expire_s = expire_s
        self.learned: dict[tuple[str, int], float] = {}     # address -> last heard (wall s)

    def heard(self, addr: tuple[str, int], now: float) -> None:
        """A message from ``addr`` was accepted: answer it from now on."""
        if addr in self.configured:
            return
        if addr not in self.learned and len(self.learned) >= self.max_learned:
            del self.learned[min(self.learned, key=self.learned.get)]
        self.learned[addr] = now

    def expire(self, now: float) -> None:
        for addr in [a for a, t in self.learned.items() if now - t > self.expire_s]:
            del self.learned[addr]

    def __iter__(self):
        yield from self.configured
        yield from list(self.learned)

    def __contains__(self, addr) -> bool:
        return addr in self.configured or addr in self.learned

    def __len__(self) -> int:
        return len(self.configured) + len(self.learned)
