"""`deixis health SERVICE`: exit 0 when the service's ServiceStatus says "running", else 1.

For container health checks (and scripts): it joins the cell's network with the same settings
the service has, waits for one status message on `deixis/{cell}/status/{service}` and prints it
as a JSON line. No status within the timeout, a service still starting, stopping or degraded
(a required input silent too long: the key and its age are named), or no network at all (said
within a second, not after the timeout): unhealthy.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from typing import Any

from cli.args import positive
from schemas import keys
from schemas.jsonview import dumps
from schemas.status import ServiceStatus
from services.runtime.bridge import Policy
from services.runtime.node import Node
from services.runtime.session import unreachable, wait_linked
from services.runtime.staleness import describe
from settings import Settings


async def check(settings: Settings, service: str, timeout_s: float) -> tuple[bool, dict[str, Any]]:
    try:
        node = Node("health", settings, announce=False)
    except ConnectionError as exc:
        return False, {"service": service, "healthy": False, "reason": str(exc)}
    try:
        if not await wait_linked(node.session):
            return False, {
                "service": service,
                "healthy": False,
                "reason": unreachable(settings.zenoh),
            }
        sub = node.subscribe(keys.status(settings.cell, service), ServiceStatus, Policy.LATEST)
        try:
            item = await asyncio.wait_for(anext(aiter(sub)), timeout_s)
        except TimeoutError:
            return False, {
                "service": service,
                "healthy": False,
                "reason": f"no status on {keys.status(settings.cell, service)} in {timeout_s:g} s",
            }
        st = item.msg
        healthy = st.state == "running"
        return healthy, {
            "service": service,
            "healthy": healthy,
            "state": st.state,
            "instance": st.instance,
            "uptime_s": round(st.uptime_s, 1),
            "age_s": round(time.time() - st.stamp, 2),
            "published": sum(st.published.values()),
            "rejected": sum(st.rejected.values()),
            "dropped": sum(st.dropped.values()),
            "detail": st.detail,
            "zenoh_outages": int(st.metrics.get("zenoh_outages", 0)),
            "stale": st.stale,
        }
    finally:
        await node.close()


def run_health(settings: Settings, args: argparse.Namespace) -> int:
    try:
        service = keys.chunk(args.service, "service")
    except ValueError as exc:
        print(f"deixis health: {exc}", file=sys.stderr)
        return 2
    timeout = args.timeout if args.timeout is not None else 3 * settings.status_interval_s + 1
    healthy, report = asyncio.run(check(settings, service, timeout))
    print(dumps(report), flush=True)
    if not healthy:
        why = report.get("reason") or f"state {report.get('state')}"
        stale = report.get("stale") or {}
        if stale:
            why += ": " + describe(stale)
        print(f"deixis health: {service} is not healthy: {why}", file=sys.stderr)
    return 0 if healthy else 1


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("service", help="camera, pose, pointer, snap, orchestrator, or an instance name")
    p.add_argument(
        "--timeout",
        type=positive,
        default=None,
        help="seconds to wait for its status (default 3 status intervals + 1)",
    )


run = run_health
