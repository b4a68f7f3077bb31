"""Link faults: seeded datagram loss and fixed latency, each way (a dead link is the engine's --kill)."""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass, field

Address = tuple[str, int]


@dataclass
class FaultModel:
    """Drops each datagram with probability ``loss`` and delays the rest by ``latency_s`` (both ways)."""

    loss: float = 0.0
    latency_s: float = 0.0
    seed: int = 0
    dropped_in: int = 0
    dropped_out: int = 0
    _rng: random.Random = field(init=False, repr=False)
    inbound: deque[tuple[float, int, bytes, Address]] = field(default_factory=deque)
    outbound: deque[tuple[float, int, bytes, Address]] = field(default_factory=deque)

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss < 1.0:
            raise ValueError(f"loss must be in [0, 1), got {self.loss}")
        if self.latency_s < 0:
            raise ValueError(f"latency must be >= 0, got {self.latency_s}")
        self._rng = random.Random(self.seed)

    def drop_in(self) -> bool:
        if self.loss and self._rng.random() < self.loss:
            self.dropped_in += 1
            return True
        return False

    def drop_out(self) -> bool:
        if self.loss and self._rng.random() < self.loss:
            self.dropped_out += 1
            return True
        return False

    @staticmethod
    def due(queue: deque[tuple[float, int, bytes, Address]], now: float) -> list[tuple[int, bytes, Address]]:
        """Pop what is due (one fixed latency keeps each queue in time order)."""
        out = []
        while queue and queue[0][0] <= now:
            _, index, data, addr = queue.popleft()
            out.append((index, data, addr))
        return out
