"""`deixis router`: a Zenoh router for cell PCs without zenohd (a Python session in router mode).

It reads the same JSON5 config zenohd does (deploy/zenoh/router.json5), so moving to zenohd
later changes the binary, not the config. Plugins (REST, remote-api) need zenohd; the Python
router accepts their config and ignores it. `--cfg KEY:JSON5` overrides one key, as zenohd's.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import sys

import zenoh

from services.runtime.notify import Notifier
from settings import Settings, SettingsError

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"


def router_config(config_file: str | None, listen: list[str], cfg: list[str]) -> zenoh.Config:
    """The router's config: the file (or defaults), then --listen, then --cfg overrides."""
    if config_file:
        try:
            conf = zenoh.Config.from_file(config_file)
        except Exception as exc:
            raise SettingsError(f"Zenoh config file {config_file} cannot be used: {exc}") from exc
    else:
        conf = zenoh.Config()
        conf.insert_json5("scouting/multicast/enabled", "false")
        listen = listen or [DEFAULT_LISTEN]
    conf.insert_json5("mode", '"router"')
    if listen:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    for item in cfg:
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise SettingsError(
                f"--cfg {item!r}: expected KEY:JSON5, e.g. 'listen/endpoints:[...]'"
            )
        try:
            conf.insert_json5(key, value)
        except Exception as exc:
            raise SettingsError(f"--cfg {item!r}: {exc}") from exc
    return conf


async def serve_router(conf: zenoh.Config) -> int:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    notifier = Notifier()
    try:
        session = await asyncio.to_thread(zenoh.open, conf)
    except Exception as exc:
        print(f"deixis router: cannot start: {exc}", file=sys.stderr)
        return 3
    endpoints = conf.get_json("listen/endpoints")
    print(f"deixis router {session.info.zid()}: listening on {endpoints}", file=sys.stderr)
    notifier.ready(f"listening on {endpoints}")
    try:
        while not stop.is_set():
            notifier.watchdog()
            links = len(session.info.routers_zid()) + len(session.info.peers_zid())
            notifier.status(f"listening on {endpoints}; {links} routers and peers linked")
            try:
                await asyncio.wait_for(stop.wait(), notifier.watchdog_s or 5.0)
            except TimeoutError:
                pass
    finally:
        notifier.stopping()
        session.close()  # type: ignore[no-untyped-call]
    return 0


def run_router(args: argparse.Namespace) -> int:
    conf = router_config(args.config, args.listen, args.cfg)
    return asyncio.run(serve_router(conf))


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", default=None, help="router JSON5 config (deploy/zenoh/router.json5)")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT")
    p.add_argument("--cfg", action="append", default=[], metavar="KEY:JSON5", help="override")


def log_name(_: argparse.Namespace) -> str:
    return "router"


def run(_: Settings, args: argparse.Namespace) -> int:
    return run_router(args)
