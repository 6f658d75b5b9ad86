"""`deixis task pick|place|give`: send a task goal to the orchestrator and follow it.

Feedback goes to stderr as it arrives; the last stdout line is the outcome as JSON. Exit 0 when
the task SUCCEEDED, 1 otherwise; Ctrl-C cancels the goal (and waits, bounded, for CANCELED).
No router or peer reachable within a second: one line and exit 1, nothing sent. No orchestrator
serving yet: one line at once, then up to `--wait` seconds for one (it may be starting).
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
import time
from typing import Any

from cli.args import positive, seconds_or_zero
from schemas import keys
from schemas.action import TaskFeedback, TaskGoal, TaskResult
from schemas.jsonview import dumps
from services.runtime.actions import ActionClient
from services.runtime.node import Node
from services.runtime.session import unreachable, wait_linked
from settings import Settings

#: Wait this long for an orchestrator to come up (`deixis up` may have just started it).
SERVER_WAIT_S = 10.0
CANCEL_WAIT_S = 3.0


async def _orchestrator_ready(
    client: ActionClient[TaskResult, TaskFeedback], cell: str, wait_s: float
) -> bool:
    """Whether the orchestrator's action server holds its token now or within `wait_s`;
    its absence is said at once, not after the wait."""
    if await client.server_alive(0.3):
        return True
    print(
        f"deixis task: no orchestrator serves tasks in cell {cell!r} "
        f"(no token on {client.prefix}/_action/alive/*); "
        + (f"waiting up to {wait_s:g} s for one" if wait_s > 0 else "not waiting (--wait 0)"),
        file=sys.stderr,
        flush=True,
    )
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        if await client.server_alive(0.3):
            return True
        await asyncio.sleep(0.2)
    print(
        "deixis task: no orchestrator came up: start one (`deixis up`, or "
        "`deixis run orchestrator`) with the same cell and zenoh settings",
        file=sys.stderr,
        flush=True,
    )
    return False


async def _task(settings: Settings, args: argparse.Namespace) -> int:
    node = Node("task", settings, announce=False)
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        if not await wait_linked(node.session):
            print(f"deixis task: {unreachable(settings.zenoh)}", file=sys.stderr, flush=True)
            return 1
        client: ActionClient[TaskResult, TaskFeedback] = ActionClient(
            node, keys.orchestrator_action(settings.cell), TaskResult, TaskFeedback
        )
        if not await _orchestrator_ready(client, settings.cell, args.wait):
            return 1
        goal = TaskGoal(
            task=args.task,
            object=args.object,
            criterion=args.criterion,
            timeout_s=args.timeout,
        )
        g = await client.send_goal(goal)
        last: dict[str, str] = {}

        def show(fb: TaskFeedback) -> None:
            """Each line once: strategies repeat what they wait for every half second."""
            topic = fb.text.split(":", 1)[0] if fb.stage == "selecting" else fb.stage
            if last.get(topic) != fb.text:
                last[topic] = fb.text
                print(f"[{fb.stage}] {fb.text}", file=sys.stderr, flush=True)

        g.on_feedback(show)
        if not g.done():
            print(f"deixis task: {args.task} accepted as {g.goal_id}", file=sys.stderr, flush=True)
            waiter = asyncio.ensure_future(g.wait(args.timeout + 5.0))
            stopper = asyncio.ensure_future(stop.wait())
            await asyncio.wait({waiter, stopper}, return_when=asyncio.FIRST_COMPLETED)
            stopper.cancel()
            if stop.is_set() and not g.done():
                print("deixis task: cancelling", file=sys.stderr, flush=True)
                await g.cancel()
                await g.wait(CANCEL_WAIT_S)
            waiter.cancel()
        out: dict[str, Any] = {
            "goal_id": g.goal_id,
            "status": g.status.value,
            "reason": g.reason,
            "result": None if g.result is None else g.result.model_dump(mode="json"),
        }
        print(dumps(out), flush=True)
        if stop.is_set():
            return 130
        return 0 if g.status.value == "SUCCEEDED" else 1
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
        await node.close()


def run_task(settings: Settings, args: argparse.Namespace) -> int:
    return asyncio.run(_task(settings, args))


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("task", choices=["pick", "place", "give"])
    p.add_argument("--timeout", type=positive, default=30.0, help="seconds before the task aborts")
    p.add_argument(
        "--wait",
        type=seconds_or_zero,
        default=SERVER_WAIT_S,
        metavar="S",
        help=f"seconds to wait for an orchestrator to come up (default {SERVER_WAIT_S:g}; 0: none)",
    )
    p.add_argument("--object", default=None, help="object or group already named")
    p.add_argument("--criterion", choices=["speed", "fusion"], default=None)


run = run_task
