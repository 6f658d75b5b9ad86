"""Open a Zenoh session from settings: mode, endpoints, scouting, an optional JSON5 config file."""

from __future__ import annotations

import asyncio
import json
import logging
import re
import socket
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from settings import SettingsError
from settings.zenoh import ZenohSettings

log = logging.getLogger(__name__)

#: How long a command-line tool waits for its first router or peer, after the session opened,
#: before it says none answers. A peer's open returns once it reached a router, or after Zenoh's
#: scouting delay when it reached none; this is the margin for a slow handshake.
LINK_WAIT_S = 0.5
#: A tool's scouting delay without multicast scouting (Zenoh's default, 500 ms, is for finding
#: peers by multicast): the open that reached nothing returns sooner, to say so sooner.
TOOL_SCOUTING_DELAY_MS = 100
#: How a session retries a router or peer it lost (Zenoh's defaults: from 1 s, doubling up to
#: 4 s, so a router back after a long outage was found up to 4 s late). A connect attempt to
#: a closed port costs little, and the pipeline must resume within 2 s of its router.
RECONNECT_RETRY = {"period_init_ms": 200, "period_max_ms": 500, "period_increase_factor": 1.5}
_RUST_SOURCE = re.compile(r"\s*\bat /\S+?\.rs:\d+\.?")
_JSON5_MESSAGE = re.compile(r'msg: "(.*?)", location')
_PARSE_ERROR = re.compile(r"-->\s*(\d+:\d+).*\n\s*=\s*([^\n]+)", re.S)


def zenoh_reason(exc: BaseException) -> str:
    """Zenoh's error text for a person: one line, without Rust source paths or JSON5 wrapping."""
    text = str(exc)
    wrapped = _JSON5_MESSAGE.search(text)
    if wrapped:
        text = wrapped.group(1).replace("\\n", "\n")
    parse = _PARSE_ERROR.search(text)  # a JSON5 syntax error drawn over several lines
    if parse:
        text = f"{parse.group(2).strip()} (at line:column {parse.group(1)})"
    return " ".join(_RUST_SOURCE.sub("", text).split())


def build_config(
    settings: ZenohSettings, *, listen: list[str] | None = None, tool: bool = False
) -> zenoh.Config:
    """Zenoh config: the file named by settings (or ZENOH_CONFIG) first, then our settings on top.

    `tool`: a command-line tool's session, which shortens the scouting delay when there is no
    multicast scouting to wait for."""
    if settings.config_file:
        path = Path(settings.config_file)
        if not path.is_file():
            raise SettingsError(f"Zenoh config file {path} does not exist (zenoh.config_file)")
        try:
            conf = zenoh.Config.from_file(str(path))
        except Exception as exc:
            raise SettingsError(f"Zenoh config file {path} is invalid: {exc}") from exc
        # A config file is the whole truth about endpoints; only a certificate comes on top
        # (one client config for the PC, one certificate per service).
        apply_tls(conf, settings)
        return conf
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(settings.mode))
    endpoints = settings.listen if listen is None else listen
    conf.insert_json5("connect/endpoints", json.dumps(settings.connect))
    conf.insert_json5("listen/endpoints", json.dumps(endpoints))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast_scouting))
    if tool and not settings.multicast_scouting:
        conf.insert_json5("scouting/delay", json.dumps(TOOL_SCOUTING_DELAY_MS))
    if settings.mode == "peer":
        # Keep retrying the hub: services may start before `deixis up`'s hub or a router.
        conf.insert_json5(
            "connect/timeout_ms", json.dumps({"peer": -1, "client": -1, "router": -1})
        )
        conf.insert_json5(
            "connect/exit_on_failure", json.dumps({"peer": False, "client": False, "router": False})
        )
    conf.insert_json5("connect/retry", json.dumps(RECONNECT_RETRY))
    conf.insert_json5("transport/shared_memory/enabled", json.dumps(settings.shared_memory))
    apply_tls(conf, settings)
    return conf


def apply_tls(conf: zenoh.Config, settings: ZenohSettings) -> None:
    """Mutual TLS from the `zenoh.tls_*` settings: the CA bundle to check peers against, and this
    process's certificate on both sides of a link (it presents it when connecting to a router,
    and when it listens on a `tls/` endpoint itself). No-op without them."""
    if not settings.tls:
        return
    files = {
        "zenoh.tls_root_ca": settings.tls_root_ca,
        "zenoh.tls_certificate": settings.tls_certificate,
        "zenoh.tls_private_key": settings.tls_private_key,
    }
    for field, name in files.items():
        if name is None or not Path(name).is_file():
            raise SettingsError(f"{field}: {name} does not exist (`deixis certs --out DIR`)")
    tls = "transport/link/tls/"
    conf.insert_json5(tls + "root_ca_certificate", json.dumps(settings.tls_root_ca))
    conf.insert_json5(tls + "enable_mtls", "true")
    for side in ("connect", "listen"):
        conf.insert_json5(f"{tls}{side}_certificate", json.dumps(settings.tls_certificate))
        conf.insert_json5(f"{tls}{side}_private_key", json.dumps(settings.tls_private_key))


def tls_hint(endpoints: list[str]) -> str:
    """What to check when a `tls/` router did not answer: a TLS router that refuses our
    certificate (or whose certificate we refuse) looks the same from here as no router."""
    if not any(e.startswith("tls/") for e in endpoints):
        return ""
    return (
        " (over tls/ a refused certificate looks the same: check zenoh.tls_* and that both "
        "certificates are of the CA in the other's trust file)"
    )


class RouterUnreachable(ConnectionError):
    """None of the configured endpoints answered (a client without its router): worth retrying."""


class EndpointInUse(ConnectionError):
    """Another process already listens on the endpoint this one must listen on."""


def listen_failure(endpoint: str, exc: BaseException, fix: str) -> ConnectionError:
    """One line for a session that could not listen: which endpoint, and `fix` when it is taken."""
    reason = zenoh_reason(exc)
    if "in use" in reason.lower():
        return EndpointInUse(
            f"{endpoint} is already in use (another `deixis up` or a Zenoh router listens "
            f"there): stop that one, or {fix}"
        )
    return ConnectionError(f"cannot listen on {endpoint}: {reason}")


def free_neighbour(endpoint: str, tries: int = 20) -> str | None:
    """A free TCP port near the endpoint's on the same address, as an endpoint; None if unsure."""
    proto, _, address = endpoint.partition("/")
    host, sep, port_text = address.rpartition(":")
    if proto != "tcp" or not sep or not port_text.isdigit():
        return None
    for port in range(int(port_text) + 1, min(int(port_text) + 1 + tries, 65536)):
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
            try:
                s.bind((host.strip("[]"), port))
            except OSError:
                continue
        return f"{proto}/{host}:{port}"
    return None


def connect_endpoints(settings: ZenohSettings) -> list[str]:
    """The endpoints a session will try: the config file's when there is one, else the settings'."""
    if settings.config_file and Path(settings.config_file).is_file():
        try:
            conf = zenoh.Config.from_file(settings.config_file)
            found = json.loads(conf.get_json("connect/endpoints"))
        except Exception:
            return list(settings.connect)
        if isinstance(found, dict):  # per-mode endpoints: {router: [...], peer: [...], ...}
            return [str(e) for eps in found.values() for e in eps]
        return [str(e) for e in found]
    return list(settings.connect)


def open_session(
    settings: ZenohSettings, *, listen: list[str] | None = None, tool: bool = False
) -> zenoh.Session:
    """Open the session; a failure names the endpoints tried. `tool`: see build_config."""
    conf = build_config(settings, listen=listen, tool=tool)
    try:
        session = zenoh.open(conf)
    except Exception as exc:
        # Zenoh says "Unable to connect to any of [...]" when no endpoint answered.
        kind = RouterUnreachable if "connect" in str(exc).lower() else ConnectionError
        endpoints = connect_endpoints(settings)
        hint = tls_hint(endpoints) if kind is RouterUnreachable else ""
        raise kind(
            f"cannot open a Zenoh session (mode {settings.mode}, connect "
            f"{endpoints}, listen {settings.listen}): {zenoh_reason(exc)}{hint}"
        ) from exc
    log.debug("zenoh session %s open (mode %s)", session.info.zid(), settings.mode)
    return session


def open_hub(settings: ZenohSettings) -> zenoh.Session:
    """A router-mode session listening on the hub endpoint: what `deixis up` runs for its network."""
    hub = settings.model_copy(update={"mode": "router", "connect": [], "listen": [settings.hub]})
    conf = build_config(hub)
    try:
        return zenoh.open(conf)
    except Exception as exc:
        other = free_neighbour(settings.hub) or "tcp/127.0.0.1:PORT"
        raise listen_failure(
            settings.hub,
            exc,
            f"run this cell on a free port: --set zenoh.hub={other} "
            f"--set 'zenoh.connect=[\"{other}\"]' (the same for its other commands)",
        ) from exc


async def open_session_retrying(
    settings: ZenohSettings,
    stop: asyncio.Event,
    report: Callable[[str, float], None] | None = None,
) -> zenoh.Session | None:
    """Open the session, waiting out an unreachable router with exponential backoff.

    A client started before its router (boot order, a router PC that reboots) must not give up:
    each failed attempt is logged and passed to `report(text, next_delay_s)` (systemd STATUS).
    Returns None when `stop` is set first. Other failures (a bad config) raise at once.
    """
    delay = settings.retry_initial_s
    attempt = 0
    while not stop.is_set():
        attempt += 1
        opening = _open_in_thread(settings)
        stopping = asyncio.ensure_future(stop.wait())
        waiters: set[asyncio.Future[Any]] = {opening, stopping}
        await asyncio.wait(waiters, return_when=asyncio.FIRST_COMPLETED)
        stopping.cancel()
        if not opening.done():
            opening.add_done_callback(_close_late_session)
            return None
        try:
            session = opening.result()
        except RouterUnreachable as exc:
            endpoints = ", ".join(connect_endpoints(settings)) or "(no connect endpoints)"
            text = (
                f"cannot reach Zenoh router {endpoints} (attempt {attempt}); "
                f"retrying in {delay:.1f} s"
            )
            reason = str(exc.__cause__ or exc).split(" at /")[0].rstrip()  # no Rust source path
            reason += tls_hint(connect_endpoints(settings))
            log.warning("%s: %s", text, reason)
            if report is not None:
                report(text, delay)
            try:
                await asyncio.wait_for(stop.wait(), delay)
            except TimeoutError:
                pass
            delay = min(delay * 2.0, settings.retry_max_s)
            continue
        if attempt > 1:
            log.info("reached the Zenoh router after %d attempts", attempt)
        return session
    return None


def _open_in_thread(settings: ZenohSettings) -> asyncio.Future[zenoh.Session]:
    """`open_session` on a daemon thread: a slow TCP connect must not hold up a SIGTERM exit
    (the default executor's threads are joined when the loop closes)."""
    loop = asyncio.get_running_loop()
    future: asyncio.Future[zenoh.Session] = loop.create_future()

    def settle(result: zenoh.Session | None, error: BaseException | None) -> None:
        if future.done():
            if result is not None:
                result.close()  # type: ignore[no-untyped-call]
        elif error is not None:
            future.set_exception(error)
        else:
            future.set_result(result)  # type: ignore[arg-type]

    def work() -> None:
        result: zenoh.Session | None = None
        error: BaseException | None = None
        try:
            result = open_session(settings)
        except BaseException as exc:
            error = exc
        try:
            loop.call_soon_threadsafe(settle, result, error)
        except RuntimeError:  # the loop is gone: we are exiting anyway
            pass

    threading.Thread(target=work, name="zenoh-open", daemon=True).start()
    return future


def _close_late_session(opening: asyncio.Future[zenoh.Session]) -> None:
    """A session that opened after we stopped waiting for it: close it, nobody will."""
    if not opening.cancelled() and opening.exception() is None:
        opening.result().close()  # type: ignore[no-untyped-call]


def is_linked(session: zenoh.Session) -> bool:
    """Whether the session has at least one router or peer to talk to."""
    info = session.info
    return bool(info.routers_zid()) or bool(info.peers_zid())


async def wait_linked(session: zenoh.Session, timeout_s: float = LINK_WAIT_S) -> bool:
    """Whether a router or peer links to the session within `timeout_s` (a peer session opens
    at once and joins in the background, so a tool would otherwise wait in silence)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not is_linked(session):
        if loop.time() >= deadline:
            return False
        await asyncio.sleep(0.02)
    return True


def unreachable(settings: ZenohSettings) -> str:
    """What a tool says when nothing answers: where it looked, and what to start or set."""
    endpoints = connect_endpoints(settings)
    where = f"at {', '.join(endpoints)}" if endpoints else "(no connect endpoints)"
    if settings.multicast_scouting:
        where += " or by multicast scouting"
    fix = (
        f"or set connect/endpoints in {settings.config_file}"
        if settings.config_file
        else "or set zenoh.connect"
    )
    return f"no Zenoh router or peer reachable {where}: start `deixis up` or a router, {fix}"
