"""When a supervisor restarts a dead service, as systemd's `Restart=on-failure` would (pure).

A crash (exit 1, a signal) is restarted after a delay that doubles from `first_s` to `max_s`;
a run that lasted `reset_after_s` starts the count over. Exit 2 (bad settings) and 3 (missing
hardware, an unusable input, another instance of the name) would fail the same way again, so
they are not restarted; nor is a service that keeps dying right after each start (`burst`
times in a row), nor one that ended by itself (exit 0).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Exit codes that a restart cannot mend, and why (services/runtime/lifecycle.py).
FINAL_CODES: dict[int, str] = {
    2: "bad settings (exit 2)",
    3: "missing hardware, an unusable input or another instance of it (exit 3)",
}


@dataclass(frozen=True)
class RestartPolicy:
    first_s: float = 0.5
    max_s: float = 8.0
    reset_after_s: float = 10.0
    burst: int = 5

    def delay_s(self, failures: int) -> float:
        """The wait before restart number `failures` (1-based) of a run of quick failures."""
        return float(min(self.max_s, self.first_s * 2 ** max(0, failures - 1)))


@dataclass(frozen=True)
class Decision:
    restart: bool
    delay_s: float = 0.0
    #: Why not, when not; empty for a restart and for a service that ended by itself.
    reason: str = ""


class Restarts:
    """One child's restart history: `after_exit` says what to do each time it dies."""

    def __init__(self, policy: RestartPolicy | None = None) -> None:
        self.policy = policy or RestartPolicy()
        self.count = 0
        self.failures = 0

    def after_exit(self, code: int, ran_s: float) -> Decision:
        if code == 0:
            return Decision(False)
        final = FINAL_CODES.get(code)
        if final is not None:
            return Decision(False, reason=final)
        if ran_s >= self.policy.reset_after_s:
            self.failures = 0
        self.failures += 1
        if self.failures > self.policy.burst:
            return Decision(
                False,
                reason=f"died {self.failures} times in a row, each within "
                f"{self.policy.reset_after_s:g} s of starting (last exit {code})",
            )
        self.count += 1
        return Decision(True, self.policy.delay_s(self.failures))
