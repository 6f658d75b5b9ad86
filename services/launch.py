"""A local cell: the Zenoh hub in this process and the services as child processes.

`deixis up` and `deixis bench` both run one. Children get the same cell file and `--set`
overrides the parent validated, and are stopped in reverse start order with SIGINT. With
`supervise=True` (`deixis up`) a child that dies is restarted with backoff
(`services/runtime/restart.py`); one that cannot start is given up on and reported.
"""

from __future__ import annotations

import asyncio
import ctypes
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import zenoh

from services.registry import SERVICES
from services.runtime.restart import Restarts
from services.runtime.session import open_hub
from settings import Settings, SettingsError

STOP_GRACE_S = 5.0
PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """In the child before exec: get SIGTERM if the parent dies, so no service is orphaned."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


@dataclass
class Child:
    name: str
    proc: asyncio.subprocess.Process
    lines: list[str] = field(default_factory=list)
    exit_code: int | None = None
    stopping: bool = False
    service: str = ""
    overrides: list[str] = field(default_factory=list)
    started: float = field(default_factory=time.monotonic)
    restarts: Restarts = field(default_factory=Restarts)
    #: Why the supervisor stopped restarting it (it cannot start); empty while it may run.
    gave_up: str = ""


#: Called when a supervised child is given up on: (child, why).
GiveUp = Callable[[Child, str], None]


def child_command(
    name: str,
    cell: str | None,
    overrides: list[str],
    log_level: str | None,
    instance: str | None = None,
) -> list[str]:
    cmd = [sys.executable, "-m", "cli.main", "run", name]
    if instance and instance != name:
        cmd += ["--name", instance]
    if cell:
        cmd += ["--cell", cell]
    for item in overrides:
        cmd += ["--set", item]
    if log_level:
        cmd += ["--log-level", log_level]
    return cmd


def last_error(lines: list[str]) -> str:
    """The message of a child's last ERROR log line (what it said when it gave up), or ""."""
    for line in reversed(lines):
        if " ERROR " in line:
            return line.split(": ", 1)[-1]
    return ""


class LocalCell:
    """Start with `await start(names)`, stop with `await stop()`; `hub` is the router session."""

    def __init__(
        self,
        settings: Settings,
        cell_file: str | None,
        overrides: list[str],
        log_level: str | None = None,
        echo: bool = True,
        supervise: bool = False,
        on_give_up: GiveUp | None = None,
    ) -> None:
        self.settings = settings
        self.supervise = supervise
        self._on_give_up = on_give_up
        self._stopping = False
        self._cell_file = cell_file
        self._overrides = list(overrides)
        self._log_level = log_level
        self._echo = echo
        self.children: dict[str, Child] = {}
        self.hub: zenoh.Session | None = None
        self._tasks: list[asyncio.Task[None]] = []

    @property
    def needs_hub(self) -> bool:
        """Clients join the router at `zenoh.connect` (another process or PC): no hub here."""
        return self.settings.zenoh.mode != "client"

    def open_hub(self) -> zenoh.Session:
        self.hub = open_hub(self.settings.zenoh)
        return self.hub

    async def start(self, names: list[str]) -> None:
        unknown = [n for n in names if n not in SERVICES]
        if unknown:
            raise SettingsError(
                f"services: unknown {unknown}; choose from {', '.join(sorted(SERVICES))}"
            )
        if self.hub is None and self.needs_hub:
            self.open_hub()
        for name in names:
            await self.start_instance(name, name)

    async def start_instance(
        self, label: str, service: str, extra_overrides: list[str] | None = None
    ) -> None:
        """One more child: `service` under the instance name `label` (its status key and the
        key in `children`), with `extra_overrides` after the cell's own."""
        if service not in SERVICES:
            raise SettingsError(
                f"services: unknown {service!r}; choose from {', '.join(sorted(SERVICES))}"
            )
        if label in self.children:
            raise SettingsError(f"a child named {label!r} is already running")
        if self.hub is None and self.needs_hub:
            self.open_hub()
        overrides = self._overrides + list(extra_overrides or [])
        proc = await self._spawn(label, service, overrides)
        child = Child(label, proc, service=service, overrides=overrides)
        self.children[label] = child
        self._tasks.append(asyncio.create_task(self._pump(child, proc)))
        self._tasks.append(asyncio.create_task(self._reap(child)))

    async def _spawn(
        self, label: str, service: str, overrides: list[str]
    ) -> asyncio.subprocess.Process:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        return await asyncio.create_subprocess_exec(
            *child_command(service, self._cell_file, overrides, self._log_level, label),
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.STDOUT,
            stdin=asyncio.subprocess.DEVNULL,
            env=env,
            start_new_session=True,  # Ctrl-C reaches us only; we stop the children in order
            preexec_fn=die_with_parent if sys.platform == "linux" else None,
        )

    async def _pump(self, child: Child, proc: asyncio.subprocess.Process) -> None:
        assert proc.stdout is not None
        async for raw in proc.stdout:
            line = raw.decode(errors="replace").rstrip()
            child.lines.append(line)
            del child.lines[:-50]
            if self._echo or " ERROR " in line or " WARNING " in line:
                print(f"[{child.name}] {line}", file=sys.stderr, flush=True)

    async def _reap(self, child: Child) -> None:
        while True:
            code = await child.proc.wait()
            child.exit_code = code
            if child.stopping or self._stopping:
                return
            ran_s = time.monotonic() - child.started
            print(
                f"deixis: {child.name} exited early with code {code} after {ran_s:.1f} s",
                file=sys.stderr,
            )
            for line in child.lines[-10:]:
                print(f"  [{child.name}] {line}", file=sys.stderr)
            if not self.supervise:
                return
            decision = child.restarts.after_exit(code, ran_s)
            if not decision.restart:
                if decision.reason:
                    said = last_error(child.lines)
                    child.gave_up = decision.reason + (f": {said}" if said else "")
                    print(
                        f"deixis: {child.name} cannot start: {child.gave_up}; not restarting it",
                        file=sys.stderr,
                        flush=True,
                    )
                    if self._on_give_up is not None:
                        self._on_give_up(child, child.gave_up)
                return
            print(
                f"deixis: restarting {child.name} in {decision.delay_s:g} s "
                f"(restart {child.restarts.count})",
                file=sys.stderr,
                flush=True,
            )
            await asyncio.sleep(decision.delay_s)
            if child.stopping or self._stopping:
                return
            proc = await self._spawn(child.name, child.service, child.overrides)
            child.proc, child.started, child.exit_code = proc, time.monotonic(), None
            self._tasks.append(asyncio.create_task(self._pump(child, proc)))
            if self._stopping:  # stop() began while this one was being started
                proc.send_signal(signal.SIGINT)

    async def stop(self) -> None:
        self._stopping = True
        children = list(self.children.values())
        for child in reversed(children):
            child.stopping = True
            if child.proc.returncode is None:
                child.proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + STOP_GRACE_S
        for child in children:
            remaining = max(0.1, deadline - time.monotonic())
            try:
                child.exit_code = await asyncio.wait_for(child.proc.wait(), remaining)
            except TimeoutError:
                print(f"deixis: {child.name} did not stop in time; killing it", file=sys.stderr)
                child.proc.kill()
                child.exit_code = await child.proc.wait()
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)

    def close_hub(self) -> None:
        if self.hub is not None:
            self.hub.close()  # type: ignore[no-untyped-call]
            self.hub = None

    def all_exited_cleanly(self, keep_going: bool = False) -> bool:
        """Every child stopped with 0; with `keep_going` the ones given up on do not count."""
        return all(
            c.exit_code == 0 for c in self.children.values() if not (keep_going and c.gave_up)
        )
