"""Peak resident memory of the benchmark's service processes, sampled while they run.

psutil reads each child's RSS (plus that of any process it started) every `interval_s`; the
peak per service is what a host must provide. Between two samples a short-lived peak can hide,
so the figure is a lower bound at the sampling interval.
"""

from __future__ import annotations

import asyncio
import os

import psutil

from services.launch import LocalCell

INTERVAL_S = 0.2


def rss_bytes(pid: int, descendants: bool = True) -> int | None:
    """RSS of a process (and its descendants); None once it is gone."""
    try:
        proc = psutil.Process(pid)
        total = int(proc.memory_info().rss)
        for child in proc.children(recursive=True) if descendants else []:
            try:
                total += int(child.memory_info().rss)
            except (psutil.NoSuchProcess, psutil.AccessDenied):
                continue
        return total
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return None


class RssSampler:
    """`await run()` until cancelled; `peak` maps each child's name to its largest RSS (bytes)."""

    def __init__(self, cell: LocalCell, interval_s: float = INTERVAL_S) -> None:
        self.cell = cell
        self.interval_s = interval_s
        self.peak: dict[str, int] = {}
        self.samples = 0

    def sample(self) -> None:
        for name, child in list(self.cell.children.items()):
            if child.proc.returncode is not None:
                continue
            rss = rss_bytes(child.proc.pid)
            if rss is not None:
                self.peak[name] = max(self.peak.get(name, 0), rss)
        own = rss_bytes(os.getpid(), descendants=False)  # the hub and the probes
        if own is not None:
            self.peak["bench"] = max(self.peak.get("bench", 0), own)
        self.samples += 1

    async def run(self) -> None:
        while True:
            self.sample()
            await asyncio.sleep(self.interval_s)
