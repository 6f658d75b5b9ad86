"""`deixis router`: a Zenoh router for cell PCs without zenohd (a Python session in router mode).

It reads the same JSON5 config zenohd does (deploy/zenoh/router.json5), so moving to zenohd
later changes the binary, not the config. Plugins (REST, remote-api) need zenohd; the Python
router accepts their config and ignores it. `--cfg KEY:JSON5` overrides one key, as zenohd's.

Where it listens: `--listen`, else the `--config` file's endpoints, else `zenoh.hub` when the
cell (file, `DEIXIS_ZENOH__HUB` or `--set`) names it, else tcp/0.0.0.0:7447 on all interfaces,
which it says. Of the other `[zenoh]` settings only `multicast_scouting` applies (without
--config): `mode`, `connect` and `listen` describe the services' sessions, not the router's.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import sys

import zenoh

from services.runtime.notify import Notifier
from services.runtime.session import apply_tls, listen_failure, zenoh_reason
from settings import Settings, SettingsError
from settings.zenoh import ZenohSettings

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"
_ALL = ("0.0.0.0", "[::]", "::")
_LOCAL = ("localhost", "[::1]", "::1")


def router_config(
    config_file: str | None,
    listen: list[str],
    cfg: list[str],
    zenoh_settings: ZenohSettings | None = None,
) -> zenoh.Config:
    """The router's config: the file (or the cell's hub, or defaults), then `zenoh.tls_*`, then
    --listen, then --cfg."""
    if config_file:
        try:
            conf = zenoh.Config.from_file(config_file)
        except Exception as exc:
            raise SettingsError(
                f"Zenoh config file {config_file} cannot be used: {zenoh_reason(exc)}"
            ) from exc
    else:
        conf = zenoh.Config()
        zs = zenoh_settings or ZenohSettings()
        scouting = zs.multicast_scouting
        conf.insert_json5("scouting/multicast/enabled", json.dumps(scouting))
        listen = listen or ([zs.hub] if "hub" in zs.model_fields_set else [DEFAULT_LISTEN])
    conf.insert_json5("mode", '"router"')
    if zenoh_settings is not None:
        apply_tls(conf, zenoh_settings)  # the router's own certificate, from zenoh.tls_*
    if listen:
        try:
            conf.insert_json5("listen/endpoints", json.dumps(listen))
        except Exception as exc:
            raise SettingsError(f"--listen {' '.join(listen)}: {zenoh_reason(exc)}") from exc
    for item in cfg:
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise SettingsError(
                f"--cfg {item!r}: expected KEY:JSON5, e.g. 'listen/endpoints:[...]'"
            )
        try:
            conf.insert_json5(key, value)
        except Exception as exc:
            raise SettingsError(f"--cfg {item!r}: {zenoh_reason(exc)}") from exc
    return conf


def listen_endpoints(conf: zenoh.Config) -> list[str]:
    """The endpoints a router config listens on (a list, or one list per mode)."""
    found = json.loads(conf.get_json("listen/endpoints"))
    if isinstance(found, dict):
        found = found.get("router", [e for eps in found.values() for e in eps])
    return [str(e) for e in found]


def describe(endpoint: str) -> str:
    """`tcp/0.0.0.0:7447 (all interfaces)`: who can reach an endpoint, said with it."""
    address = endpoint.partition("/")[2].split("?")[0].split("#")[0]
    host = address.rpartition(":")[0]
    if host in _ALL:
        return f"{endpoint} (all interfaces)"
    if host.startswith("127.") or host in _LOCAL:
        return f"{endpoint} (this machine only)"
    return endpoint


async def serve_router(conf: zenoh.Config) -> int:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    notifier = Notifier()
    endpoints = listen_endpoints(conf)
    where = ", ".join(describe(e) for e in endpoints) or "no endpoint"
    try:
        session = await asyncio.to_thread(zenoh.open, conf)
    except Exception as exc:
        failure = listen_failure(
            ", ".join(endpoints) or "(no endpoint)",
            exc,
            "listen elsewhere with --listen tcp/0.0.0.0:PORT (and point zenoh.connect at it)",
        )
        print(f"deixis router: cannot start: {failure}", file=sys.stderr)
        return 3
    print(f"deixis router {session.info.zid()}: listening on {where}", file=sys.stderr, flush=True)
    notifier.ready(f"listening on {where}")
    try:
        while not stop.is_set():
            notifier.watchdog()
            links = len(session.info.routers_zid()) + len(session.info.peers_zid())
            notifier.status(f"listening on {where}; {links} routers and peers linked")
            try:
                await asyncio.wait_for(stop.wait(), notifier.watchdog_s or 5.0)
            except TimeoutError:
                pass
    finally:
        notifier.stopping()
        session.close()  # type: ignore[no-untyped-call]
    return 0


def register(p: argparse.ArgumentParser) -> None:
    p.description = (
        "A Zenoh router (a Python session in router mode) for PCs without zenohd. It listens on "
        f"--listen, else the --config file's endpoints, else zenoh.hub when the cell sets it, "
        f"else {DEFAULT_LISTEN} (all interfaces)."
    )
    p.add_argument(
        "--config", default=None, metavar="FILE", help="router JSON5 config, as zenohd's"
    )
    p.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help=f"listen here (repeatable; default zenoh.hub when set, else {DEFAULT_LISTEN}, "
        "all interfaces)",
    )
    p.add_argument(
        "--cfg",
        action="append",
        default=[],
        metavar="KEY:JSON5",
        help="override one config key, e.g. 'listen/endpoints:[\"tcp/127.0.0.1:7447\"]'",
    )


def log_name(_: argparse.Namespace) -> str:
    return "router"


def run(settings: Settings, args: argparse.Namespace) -> int:
    conf = router_config(args.config, args.listen, args.cfg, settings.zenoh)
    return asyncio.run(serve_router(conf))
