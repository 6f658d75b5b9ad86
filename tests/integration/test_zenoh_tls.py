"""Mutual TLS between the cell's PCs: `deixis certs` makes the CA and certificates, a `deixis
router` process runs deploy/zenoh/acl/router-tls.json5 on a loopback port, and client sessions
are built from deploy/zenoh/acl/service-tls.json5 plus the `zenoh.tls_*` settings, as a service's
would be. A certificate of the cell CA links and exchanges samples; none, or one of another CA,
cannot link; the router's ACL lets only CN "orchestrator" put a robot command; a CA bundle of
two CAs (a rotation's overlap) admits the certificates of both."""

from __future__ import annotations

import json
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from schemas import keys
from services.runtime.session import RouterUnreachable, build_config, open_session
from settings.zenoh import ZenohSettings
from tests.helpers.net import free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd, wait_until

pytestmark = pytest.mark.integration

ACL_DIR = ROOT / "deploy" / "zenoh" / "acl"


def make_certs(out: Path, *extra: str) -> None:
    done = subprocess.run(
        deixis_cmd("certs", "--out", str(out), *extra),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr


@pytest.fixture(scope="module")
def cell_certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("certs")
    make_certs(out)
    return out


def start_router(certs: Path, endpoint: str) -> subprocess.Popen[str]:
    tls = "transport/link/tls/"
    proc = subprocess.Popen(
        deixis_cmd(
            "router",
            "--config",
            str(ACL_DIR / "router-tls.json5"),
            "--cfg",
            f"listen/endpoints:{json.dumps([endpoint])}",
            "--cfg",
            f"{tls}root_ca_certificate:{json.dumps(str(certs / 'trust.pem'))}",
            "--cfg",
            f"{tls}listen_certificate:{json.dumps(str(certs / 'router.pem'))}",
            "--cfg",
            f"{tls}listen_private_key:{json.dumps(str(certs / 'router.key'))}",
        ),
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    assert proc.stderr is not None
    line = proc.stderr.readline()  # "deixis router ZID: listening on [...]"
    assert "listening on" in line, line + proc.stderr.read()
    return proc


def stop(proc: subprocess.Popen[str]) -> None:
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


@pytest.fixture(scope="module")
def tls_router(cell_certs: Path) -> Iterator[str]:
    endpoint = f"tls/127.0.0.1:{free_port()}"
    proc = start_router(cell_certs, endpoint)
    try:
        yield endpoint
    finally:
        stop(proc)


def client_config(endpoint: str, trust: Path, cert: Path | None) -> zenoh.Config:
    """What a service builds: the client config file, its certificate from the settings."""
    files = {}
    if cert is not None:
        files = {
            "tls_root_ca": str(trust),
            "tls_certificate": str(cert),
            "tls_private_key": str(cert.with_suffix(".key")),
        }
    zs = ZenohSettings(config_file=str(ACL_DIR / "service-tls.json5"), **files)
    conf = build_config(zs)
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    if cert is None:  # the CA is known, but there is no certificate to present
        conf.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(trust)))
    return conf


def client(endpoint: str, certs: Path, name: str) -> zenoh.Session:
    return zenoh.open(client_config(endpoint, certs / "trust.pem", certs / f"{name}.pem"))


def test_a_cell_certificate_links_and_only_the_orchestrator_commands_the_robot(
    tls_router: str, cell_certs: Path
) -> None:
    command_key = keys.robot_command("demo")
    pointer_key = keys.pointer_hand("demo", "cam0", "right")
    # The robot side, a cell service's certificate, from the cell's settings alone (no file).
    robot = open_session(
        ZenohSettings(
            mode="client",
            connect=[tls_router],
            listen=[],
            tls_root_ca=str(cell_certs / "trust.pem"),
            tls_certificate=str(cell_certs / "ros2.pem"),
            tls_private_key=str(cell_certs / "ros2.key"),
        )
    )
    pointer = client(tls_router, cell_certs, "pointer")
    orchestrator = client(tls_router, cell_certs, "orchestrator")
    sessions = (robot, pointer, orchestrator)
    assert all(s.info.routers_zid() for s in sessions)
    commands: list[bytes] = []
    points: list[bytes] = []
    subs = [
        robot.declare_subscriber(
            "deixis/*/robot/command", lambda s: commands.append(s.payload.to_bytes())
        ),
        robot.declare_subscriber(
            "deixis/*/pointer/**", lambda s: points.append(s.payload.to_bytes())
        ),
    ]
    try:
        time.sleep(0.5)  # subscriptions reach the router
        # Denied first, then an allowed put on the same link: a delivered command would arrive
        # before the point.
        pointer.put(command_key, b"from pointer")
        pointer.put(pointer_key, b"point over TLS")
        assert wait_until(lambda: points == [b"point over TLS"], timeout=5), points
        orchestrator.put(command_key, b"from orchestrator")
        assert wait_until(lambda: len(commands) >= 1, timeout=5), commands
        time.sleep(0.3)
        assert commands == [b"from orchestrator"]
    finally:
        for sub in subs:
            sub.undeclare()  # type: ignore[no-untyped-call]
        for session in sessions:
            session.close()  # type: ignore[no-untyped-call]


def test_no_certificate_or_another_cas_cannot_link(
    tls_router: str, cell_certs: Path, tmp_path: Path
) -> None:
    """A client session without a valid certificate fails to open (measured: the handshake is
    refused within milliseconds; Zenoh reports that no endpoint could be reached), so it cannot
    put or receive anything; a subscriber of the cell sees none of its puts."""
    other = tmp_path / "other"
    make_certs(other, "--client", "orchestrator")  # same CN, another CA
    got: list[bytes] = []
    listener = client(tls_router, cell_certs, "pointer")
    sub = listener.declare_subscriber("deixis/**", lambda s: got.append(s.payload.to_bytes()))
    attempts = {
        "no certificate": client_config(tls_router, cell_certs / "trust.pem", None),
        "another CA's certificate": client_config(
            tls_router, cell_certs / "trust.pem", other / "orchestrator.pem"
        ),
        "another CA's certificate and trust": client_config(
            tls_router, other / "trust.pem", other / "orchestrator.pem"
        ),
    }
    try:
        time.sleep(0.3)
        for what, conf in attempts.items():
            try:
                intruder = zenoh.open(conf)
            except zenoh.ZError as exc:
                assert "connect" in str(exc).lower(), (what, exc)
                continue
            # Should a future Zenoh open without its router, it must at least stay unlinked.
            intruder.put(keys.robot_command("demo"), what.encode())
            time.sleep(0.5)
            linked = intruder.info.routers_zid()
            intruder.close()  # type: ignore[no-untyped-call]
            pytest.fail(f"{what}: the session opened (routers {linked})")
        # A service's session from the cell's settings alone (no config file): it is told that
        # the router may have refused its certificate, and which settings to check.
        zs = ZenohSettings(
            mode="client",
            connect=[tls_router],
            listen=[],
            tls_root_ca=str(cell_certs / "trust.pem"),
            tls_certificate=str(other / "orchestrator.pem"),
            tls_private_key=str(other / "orchestrator.key"),
        )
        with pytest.raises(RouterUnreachable, match=r"check zenoh\.tls_\*"):
            open_session(zs)
        time.sleep(0.3)
        assert got == []
    finally:
        sub.undeclare()  # type: ignore[no-untyped-call]
        listener.close()  # type: ignore[no-untyped-call]


def test_a_ca_rotation_trusts_both_cas_during_the_overlap(tmp_path: Path) -> None:
    """`deixis certs --new-ca --trust OLD/ca.pem`: trust.pem holds both CA certificates, and a
    router on the new CA admits a client still presenting the old CA's certificate, as well as
    one with the new; a client certificate of a third CA stays out."""
    old, new, third = tmp_path / "old", tmp_path / "new", tmp_path / "third"
    make_certs(old, "--client", "pointer")
    make_certs(new, "--new-ca", "--trust", str(old / "ca.pem"), "--client", "pointer")
    make_certs(third, "--client", "pointer")
    assert (new / "trust.pem").read_bytes().count(b"BEGIN CERTIFICATE") == 2
    endpoint = f"tls/127.0.0.1:{free_port()}"
    proc = start_router(new, endpoint)
    sessions = []
    try:
        for leaf in (old, new):
            conf = client_config(endpoint, new / "trust.pem", leaf / "pointer.pem")
            sessions.append(zenoh.open(conf))
        assert all(s.info.routers_zid() for s in sessions)
        with pytest.raises(zenoh.ZError):
            zenoh.open(client_config(endpoint, new / "trust.pem", third / "pointer.pem"))
    finally:
        for session in sessions:
            session.close()  # type: ignore[no-untyped-call]
        stop(proc)


def test_bench_tls_times_both_transports() -> None:
    done = subprocess.run(
        deixis_cmd("bench", "tls", "--rounds", "5", "--opens", "2", "--json"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert set(report["rtt_ms"]) == {
        f"{t}/{size}" for t in ("tcp", "tls") for size in ("point_300B", "frame_1.5MB")
    }
    for case in report["rtt_ms"].values():
        assert case["n"] == 5 and case["lost"] == 0 and case["median"] > 0
    assert all(report["open_ms"][t]["n"] == 2 for t in ("tcp", "tls"))
