"""Zenoh's errors as one line for a person, and the router's own config and log words,
on real zenoh objects."""

from __future__ import annotations

import argparse
import socket

import pytest
import zenoh

from cli.echo import check_keyexpr
from cli.router_cmd import DEFAULT_LISTEN, describe, listen_endpoints, router_config
from cli.router_cmd import register as register_router
from services.runtime.session import free_neighbour, unreachable, zenoh_reason
from settings import SettingsError, load_settings
from settings.zenoh import ZenohSettings


def test_key_expression_errors_lose_their_rust_source_path() -> None:
    with pytest.raises(zenoh.ZError) as raised:
        zenoh.KeyExpr("a//b")
    assert " at /" in str(raised.value)  # what Zenoh says
    reason = zenoh_reason(raised.value)
    assert " at /" not in reason and "empty chunks are forbidden" in reason
    assert check_keyexpr("a//b") == (
        "empty chunks are forbidden, as well as leading and trailing slashes"
    )
    assert check_keyexpr("deixis/*/status/*") is None


def test_json5_errors_are_one_line() -> None:
    conf = zenoh.Config()
    with pytest.raises(zenoh.ZError) as raised:
        conf.insert_json5("listen/endpoints", "[")
    reason = zenoh_reason(raised.value)
    assert "\n" not in reason and "\\n" not in reason and " at /" not in reason
    assert reason.startswith("expected array"), reason


def test_the_router_listens_on_all_interfaces_by_default_and_says_so() -> None:
    conf = router_config(None, [], [])
    assert listen_endpoints(conf) == [DEFAULT_LISTEN]
    assert describe(DEFAULT_LISTEN) == "tcp/0.0.0.0:7447 (all interfaces)"
    assert describe("tcp/127.0.0.1:7450") == "tcp/127.0.0.1:7450 (this machine only)"
    assert describe("tcp/[::1]:7450") == "tcp/[::1]:7450 (this machine only)"
    assert describe("tcp/192.0.2.4:7447") == "tcp/192.0.2.4:7447"
    router = argparse.ArgumentParser(prog="deixis router")
    register_router(router)
    help_text = " ".join(router.format_help().split())
    assert "else tcp/0.0.0.0:7447 (all interfaces)" in help_text


def test_the_router_takes_the_cells_hub_only_when_the_cell_names_it() -> None:
    demo = load_settings(None, [], environ={})
    assert listen_endpoints(router_config(None, [], [], demo.zenoh)) == [DEFAULT_LISTEN]
    hub = load_settings(None, ["zenoh.hub=tcp/127.0.0.1:7450"], environ={})
    assert listen_endpoints(router_config(None, [], [], hub.zenoh)) == ["tcp/127.0.0.1:7450"]
    given = router_config(None, ["tcp/127.0.0.1:7451"], [], hub.zenoh)
    assert listen_endpoints(given) == ["tcp/127.0.0.1:7451"]  # --listen wins
    cfg = router_config(None, [], ['listen/endpoints:["tcp/127.0.0.1:7452"]'], hub.zenoh)
    assert listen_endpoints(cfg) == ["tcp/127.0.0.1:7452"]  # --cfg last


def test_router_arguments_zenoh_refuses_are_settings_errors_in_one_line() -> None:
    with pytest.raises(SettingsError, match=r"^--listen foo: Endpoints must be of the form"):
        router_config(None, ["foo"], [])
    with pytest.raises(SettingsError) as raised:
        router_config("/nonexistent/router.json5", [], [])
    assert " at /" not in str(raised.value) and "No such file" in str(raised.value)


def test_unreachable_names_where_it_looked_and_what_to_set() -> None:
    zs = ZenohSettings(connect=["tcp/127.0.0.1:7447", "tcp/10.0.0.2:7447"])
    assert unreachable(zs) == (
        "no Zenoh router or peer reachable at tcp/127.0.0.1:7447, tcp/10.0.0.2:7447: "
        "start `deixis up` or a router, or set zenoh.connect"
    )
    scouting = ZenohSettings(connect=[], multicast_scouting=True)
    assert "(no connect endpoints) or by multicast scouting" in unreachable(scouting)


def test_a_free_neighbour_port_is_offered_for_one_in_use() -> None:
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        other = free_neighbour(f"tcp/127.0.0.1:{port}")
    assert other is not None and other != f"tcp/127.0.0.1:{port}"
    assert other.startswith("tcp/127.0.0.1:")
    assert free_neighbour("udp/127.0.0.1:7447") is None
