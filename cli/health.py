"""`deixis health SERVICE`: exit 0 when the service's ServiceStatus says "running", else 1.

For container health checks (and scripts): it joins the cell's network with the same settings
the service has, waits for one status message on `deixis/{cell}/status/{service}` and prints it
as a JSON line. No status within the timeout, a service still starting, stopping or degraded,
or no network at all: unhealthy.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from typing import Any

from schemas import keys
from schemas.jsonview import dumps
from schemas.status import ServiceStatus
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings import Settings


async def check(settings: Settings, service: str, timeout_s: float) -> tuple[bool, dict[str, Any]]:
    try:
        node = Node("health", settings, announce=False)
    except ConnectionError as exc:
        return False, {"service": service, "healthy": False, "reason": str(exc)}
    try:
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
        print(f"deixis health: {service} is not healthy", file=sys.stderr)
    return 0 if healthy else 1


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("service")
    p.add_argument("--timeout", type=float, default=None, help="seconds to wait for its status")


run = run_health
