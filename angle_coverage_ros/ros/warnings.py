"""Rate-limited warnings for dropped messages: one line per topic and reason per period."""
from __future__ import annotations

import time


class RateLimitedWarnings:
    def __init__(self, logger, period: float = 2.0):
        self.logger, self.period = logger, period
        self._last: dict[tuple[str, str], float] = {}
        self._count: dict[tuple[str, str], int] = {}
        self.dropped = 0

    def __call__(self, topic: str, reason: str, dropped: bool = True) -> None:
        """Log `reason` for `topic`; dropped: a message on it was discarded."""
        self.dropped += dropped
        key = (topic, reason.split(" ")[0])
        self._count[key] = self._count.get(key, 0) + 1
        now = time.monotonic()
        if now - self._last.get(key, -1e9) >= self.period:
            n = self._count.pop(key)
            what = "dropped a message on " if dropped else ""
            more = f" ({n} times)" if n > 1 else ""
            self.logger.warning(f"{what}{topic}: {reason}{more}")
            self._last[key] = now
