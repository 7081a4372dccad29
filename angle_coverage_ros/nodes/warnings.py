"""Rate-limited warnings for dropped messages: one line per topic and reason per period."""
from __future__ import annotations

import time


class RateLimitedWarnings:
    def __init__(self, logger, period: float = 2.0):
        self.logger, self.period = logger, period
        self._last: dict[tuple[str, str], float] = {}
        self._count: dict[tuple[str, str], int] = {}
        self.dropped = 0

    def __call__(self, topic: str, reason: str) -> None:
        self.dropped += 1
        key = (topic, reason.split(" ")[0])
        self._count[key] = self._count.get(key, 0) + 1
        now = time.monotonic()
        if now - self._last.get(key, -1e9) >= self.period:
            n = self._count.pop(key)
            more = f" ({n} such messages dropped)" if n > 1 else ""
            self.logger.warning(f"dropped a message on {topic}: {reason}{more}")
            self._last[key] = now
