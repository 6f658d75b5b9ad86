"""Peak resident memory of the benchmark's service processes, sampled while they run.

psutil reads each child's RSS (plus that of any process it started) every `interval_s`; the
peak per service is what a host must provide. Between two samples a short-lived peak can hide,
so the figure is a lower bound at the sampling interval.
"""

from __future__ import annotations

import asyncio
import os
import re
from dataclasses import dataclass

import psutil

from services.launch import LocalCell

INTERVAL_S = 0.2


def _tree(pid: int, descendants: bool) -> list[psutil.Process] | None:
    """The process and (optionally) every process it started; None once it is gone."""
    try:
        proc = psutil.Process(pid)
        return [proc, *(proc.children(recursive=True) if descendants else [])]
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return None


def _rss(proc: psutil.Process) -> int | None:
    try:
        return int(proc.memory_info().rss)
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return None


def rss_bytes(pid: int, descendants: bool = True) -> int | None:
    """RSS of a process (and its descendants); None once it is gone."""
    procs = _tree(pid, descendants)
    if procs is None or (first := _rss(procs[0])) is None:
        return None
    return first + sum(r for p in procs[1:] if (r := _rss(p)) is not None)


@dataclass(frozen=True, slots=True)
class MemoryParts:
    """A process tree's resident memory split as the kernel counts it (bytes).

    `shmem` is the resident pages of shared memory (Zenoh's `/dev/shm` pools, its own and the
    ones it reads from); they fill as the pools' chunks are first touched and cannot outgrow
    `shm_mapped`, the size of the shared-memory segments mapped. `anon` + `file` is what is
    private to the process: where a leak shows.
    """

    rss: int
    anon: int
    file: int
    shmem: int
    shm_mapped: int
    shm_segments: int

    @property
    def private(self) -> int:
        return self.anon + self.file


_STATUS_FIELDS = ("RssAnon", "RssFile", "RssShmem")
_SHM_MAP = re.compile(r"^([0-9a-f]+)-([0-9a-f]+) \S+ \S+ \S+ (\d+)\s+(/dev/shm/\S+)")


def _status_parts(pid: int) -> dict[str, int] | None:
    """RssAnon, RssFile, RssShmem from /proc/PID/status (bytes); None where /proc lacks them."""
    try:
        text = open(f"/proc/{pid}/status", encoding="ascii", errors="replace").read()
    except OSError:
        return None
    parts: dict[str, int] = {}
    for line in text.splitlines():
        name, _, value = line.partition(":")
        if name in _STATUS_FIELDS:
            parts[name] = int(value.split()[0]) * 1024
    return parts if len(parts) == len(_STATUS_FIELDS) else None


def _shm_segments(pid: int) -> dict[tuple[str, int], int]:
    """The /dev/shm segments a process maps: (path, inode) -> bytes mapped (all its mappings)."""
    segments: dict[tuple[str, int], int] = {}
    try:
        with open(f"/proc/{pid}/maps", encoding="ascii", errors="replace") as maps:
            for line in maps:
                m = _SHM_MAP.match(line)
                if m is not None:
                    seg = (m.group(4), int(m.group(3)))
                    size = int(m.group(2), 16) - int(m.group(1), 16)
                    segments[seg] = segments.get(seg, 0) + size
    except OSError:
        pass
    return segments


def memory_parts(pid: int, descendants: bool = True) -> MemoryParts | None:
    """The split of `rss_bytes`; without /proc's split, everything counts as private (anon)."""
    procs = _tree(pid, descendants)
    if procs is None:
        return None
    rss = anon = file = shmem = 0
    segments: dict[tuple[str, int], int] = {}
    for i, proc in enumerate(procs):
        total = _rss(proc)
        if total is None:
            if i == 0:
                return None
            continue
        parts = _status_parts(proc.pid)
        rss += total
        if parts is None:
            anon += total
            continue
        anon += parts["RssAnon"]
        file += parts["RssFile"]
        shmem += parts["RssShmem"]
        for seg, size in _shm_segments(proc.pid).items():
            segments[seg] = max(segments.get(seg, 0), size)
    return MemoryParts(rss, anon, file, shmem, sum(segments.values()), len(segments))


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
