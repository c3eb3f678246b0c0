"""Resident memory and CPU time of a process (Linux /proc), to show that a long run stays flat."""

from __future__ import annotations

import os
import resource
import time

_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def rss_mb() -> float:
    """Current resident set size [MB] (0 where /proc is missing)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * _PAGE / 2**20
    except OSError:
        return 0.0


class RssMonitor:
    """Samples RSS; keeps the value after the first minute, the last value and the peak.

    Growth = last - after_first_minute: what a streaming run must keep near zero.
    """

    def __init__(self, warmup_s: float = 60.0) -> None:
        self._t0 = time.monotonic()
        self._warmup_s = warmup_s
        self.after_warmup = None
        self.last = rss_mb()

    def sample(self) -> None:
        self.last = rss_mb()
        if self.after_warmup is None and time.monotonic() - self._t0 >= self._warmup_s:
            self.after_warmup = self.last

    def summary(self) -> dict:
        """peak, after the first minute (None if the run was shorter), last, growth [MB]."""
        self.sample()
        usage = resource.getrusage(resource.RUSAGE_SELF)
        peak = usage.ru_maxrss / 1024.0     # kB on Linux
        growth = None if self.after_warmup is None else round(self.last - self.after_warmup, 2)
        return {"peak_rss_mb": round(peak, 1), "rss_after_first_minute_mb": self.after_warmup,
                "rss_last_mb": round(self.last, 1), "growth_after_first_minute_mb": growth,
                "cpu_s": round(usage.ru_utime + usage.ru_stime, 2)}

    def line(self) -> str:
        """One log line, parsed back by run_all (``memory: {json}``)."""
        import json
        return "memory: " + json.dumps(self.summary())
