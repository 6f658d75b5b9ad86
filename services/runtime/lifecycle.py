"""Service lifecycle: start, serve until SIGINT/SIGTERM or the body ends, ordered shutdown.

systemd (`Type=notify`) is told READY=1 once the service's keys are declared (`node.ready()`,
implicit at the first wait on a subscription), WATCHDOG=1 from a task on the event loop (a
stuck loop stops petting and gets restarted), STATUS= lines with the counters, STOPPING=1 on
shutdown. Without `$NOTIFY_SOCKET` all of that is a no-op.

Exit codes: 0 after a signal or a normal end, 2 for bad settings, 3 for missing hardware, an
unusable input (`ServiceFatal`) or another instance of the same name in the cell
(`services/runtime/unique.py`), 1 for a crash.

Every status interval the node's required streams are checked: one silent too long makes the
service `degraded` (key and age in ServiceStatus), and it is `running` again once samples flow.
"""

from __future__ import annotations

import asyncio
import logging
import signal
from collections.abc import Awaitable, Callable
from typing import Any

from services.runtime.manifest import Manifest
from services.runtime.node import Node
from services.runtime.notify import Notifier
from services.runtime.session import connect_endpoints, is_linked, open_session_retrying
from services.runtime.staleness import describe
from services.runtime.unique import TwinWatch, duplicate_message, others_alive
from settings import Settings, SettingsError

log = logging.getLogger(__name__)

SHUTDOWN_BUDGET_S = 1.5
#: Extra start-up time asked of systemd beyond each wait for the router.
START_MARGIN_S = 30.0
#: A service that has not said ready after this long is probably missing `node.ready()`.
READY_WARN_S = 60.0
#: Seconds without any router or peer before the service reports itself cut off.
UNLINKED_GRACE_S = 3.0

Body = Callable[[Node], Awaitable[None]]


class ServiceFatal(Exception):
    """A condition the service cannot serve through (no camera, unusable model): exit non-zero."""


async def serve(
    service: str, settings: Settings, body: Body, manifest: Manifest | None = None
) -> int:
    """Run `body(node)` beside the status publisher until a signal arrives or the body returns;
    the node checks its declarations against `manifest`."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    notifier = Notifier()
    try:
        return await _serve(service, settings, body, stop, notifier, manifest)
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)


async def _serve(
    service: str,
    settings: Settings,
    body: Body,
    stop: asyncio.Event,
    notifier: Notifier,
    manifest: Manifest | None = None,
) -> int:
    def waiting(text: str, delay_s: float) -> None:
        notifier.status(text)
        notifier.extend_timeout(delay_s + START_MARGIN_S)

    notifier.status("connecting to Zenoh")
    try:
        session = await open_session_retrying(settings.zenoh, stop, waiting)
    except ConnectionError as exc:
        log.error("%s", exc)
        return 3
    if session is None:
        log.info("%s stopped before the Zenoh router was reached", service)
        notifier.stopping("stopped while waiting for the Zenoh router")
        return 0
    try:
        node = Node(service, settings, session=session, manifest=manifest)
    except Exception:
        session.close()  # type: ignore[no-untyped-call]
        raise
    refuse = settings.health.duplicates == "refuse"
    twins = TwinWatch(node, refuse)
    twins.start()  # before the query: a token either predates the query or appears in the watch
    others = await others_alive(node)
    if others:
        text = duplicate_message(node.service, node.cell, node.instance, others)
        if refuse:
            log.error("%s", text)
            await node.close()
            return 3
        log.warning("%s", text)
    loop = asyncio.get_running_loop()
    code = 0
    status_task = loop.create_task(_report_forever(node, notifier))
    ready_task = loop.create_task(_ready_then_heartbeat(node, notifier))
    body_task: asyncio.Task[None] = asyncio.ensure_future(body(node))
    stop_task = loop.create_task(stop.wait())
    recheck_task = loop.create_task(twins.recheck())
    try:
        waits: set[asyncio.Future[Any]] = {body_task, stop_task, twins.conflict}
        await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
        if twins.conflict.done():
            log.error("%s", twins.conflict.result())
            code = 3
        elif body_task.done() and not body_task.cancelled():
            failure = body_task.exception()
            if isinstance(failure, ServiceFatal):
                log.error("%s", failure)
                code = 3
            elif isinstance(failure, SettingsError):
                log.error("%s", failure)
                code = 2
            elif failure is not None:
                log.error("%s crashed", service, exc_info=failure)
                code = 1
        else:
            log.info("%s stopping", service)
    finally:
        node.state = "stopping"
        notifier.stopping(status_line(node))
        for task in (body_task, stop_task, ready_task, recheck_task):
            task.cancel()
        await asyncio.wait({body_task}, timeout=SHUTDOWN_BUDGET_S / 2)
        status_task.cancel()
        await asyncio.gather(status_task, ready_task, recheck_task, return_exceptions=True)
        try:
            node.publish_status()  # the last word: final counters
        except Exception as exc:
            log.debug("final status not published: %s", exc)
        await node.close()
    return code


async def _ready_then_heartbeat(node: Node, notifier: Notifier) -> None:
    """READY=1 once the node is ready, then WATCHDOG=1 every half watchdog period."""
    try:
        await asyncio.wait_for(node.wait_ready(), READY_WARN_S)
    except TimeoutError:
        log.warning(
            "%s has not said ready after %.0f s: a service that never waits on a subscription "
            "must call node.ready() once its keys are declared",
            node.service,
            READY_WARN_S,
        )
        await node.wait_ready()
    log.info("%s ready", node.service)
    notifier.ready(status_line(node))
    if notifier.watchdog_s is None:
        return
    while True:
        notifier.watchdog()
        await asyncio.sleep(notifier.watchdog_s)


async def _report_forever(node: Node, notifier: Notifier) -> None:
    """ServiceStatus on Zenoh and a STATUS= line for systemd, every status interval.

    Also watches the links: a peer whose router is gone keeps running (Zenoh reconnects) but
    says so in the log, in STATUS and in ServiceStatus.detail.
    """
    interval = node.settings.status_interval_s
    expect_link = bool(connect_endpoints(node.settings.zenoh))
    unlinked_since: float | None = None
    cut_off = ""
    loop = asyncio.get_running_loop()
    outages = OutageMeter(node.metrics)
    while True:
        if expect_link:
            outages.poll(_router_ids(node), is_linked(node.session), loop.time())
            if is_linked(node.session):
                unlinked_since = None
                if cut_off:
                    log.info("%s reaches the Zenoh network again", node.service)
                    if node.detail == cut_off:
                        node.detail = ""
                    cut_off = ""
            elif unlinked_since is None:
                unlinked_since = loop.time()
            elif not cut_off and loop.time() - unlinked_since >= UNLINKED_GRACE_S:
                endpoints = ", ".join(connect_endpoints(node.settings.zenoh))
                cut_off = f"no Zenoh router or peer reachable (connect {endpoints}); retrying"
                log.warning("%s: %s", node.service, cut_off)
                if not node.detail:
                    node.detail = cut_off
        node.check_inputs()
        node.publish_status()
        notifier.status(status_line(node, cut_off))
        await asyncio.sleep(interval)


def _router_ids(node: Node) -> frozenset[str]:
    return frozenset(str(z) for z in node.session.info.routers_zid())


class OutageMeter:
    """Counts the times the service lost its Zenoh router or peers and got them back, in
    `metrics["zenoh_outages"]`, with `metrics["zenoh_last_outage_s"]` (as long as it was seen
    unlinked, to the status interval; 0 when a router restarted between two polls, which the
    new router id gives away). After the outage every status says it happened."""

    def __init__(self, metrics: dict[str, float]) -> None:
        self.metrics = metrics
        self.routers: frozenset[str] = frozenset()
        self.unlinked_since: float | None = None
        self.was_linked = False  # a peer session opens before it links: no outage yet
        metrics.setdefault("zenoh_outages", 0.0)

    def poll(self, routers: frozenset[str], linked: bool, now: float) -> None:
        if not linked:
            if self.unlinked_since is None and self.was_linked:
                self.unlinked_since = now
            return
        self.was_linked = True
        replaced = bool(self.routers) and bool(routers) and not (routers & self.routers)
        if self.unlinked_since is not None or replaced:
            since = self.unlinked_since if self.unlinked_since is not None else now
            self.metrics["zenoh_outages"] = self.metrics.get("zenoh_outages", 0.0) + 1.0
            self.metrics["zenoh_last_outage_s"] = round(now - since, 3)
        self.unlinked_since = None
        if routers:
            self.routers = routers


def status_line(node: Node, problem: str = "") -> str:
    """One short line for `systemctl status`: state, counter totals, fps, detail."""
    c = node.counters
    parts = [
        f"{node.state}: received {c.total('received')}",
        f"published {c.total('published')}",
        f"rejected {c.total('rejected')}",
        f"dropped {c.total('dropped')}",
    ]
    fps = node.metrics.get("fps")
    if fps is not None:
        parts.append(f"{fps:.1f} fps")
    detail = "; ".join(d for d in (problem or node.detail, describe(node.stale)) if d)
    return ", ".join(parts) + (f"; {detail}" if detail else "")


def run(service: str, settings: Settings, body: Body, manifest: Manifest | None = None) -> int:
    """Blocking entry point for `deixis run SERVICE`."""
    return asyncio.run(serve(service, settings, body, manifest))
