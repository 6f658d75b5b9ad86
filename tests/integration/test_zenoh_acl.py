"""deploy/zenoh/: the configs load, and the access-control example really keeps the robot
command to the orchestrator: a router process with deploy/zenoh/acl/router.json5 and client
sessions built from the example client configs, on loopback."""

from __future__ import annotations

import json
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from schemas import keys
from tests.helpers.net import free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd, wait_until

pytestmark = pytest.mark.integration

ZENOH_DIR = ROOT / "deploy" / "zenoh"
ACL_DIR = ZENOH_DIR / "acl"


@pytest.mark.parametrize(
    "path", sorted(ZENOH_DIR.rglob("*.json5")), ids=lambda p: str(p.relative_to(ZENOH_DIR))
)
def test_every_config_loads(path: Path) -> None:
    conf = zenoh.Config.from_file(str(path))
    mode = json.loads(conf.get_json("mode"))
    assert mode in ("router", "client", "peer")
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False


def test_router_config_has_the_rest_plugin() -> None:
    conf = zenoh.Config.from_file(str(ZENOH_DIR / "router.json5"))
    assert json.loads(conf.get_json("plugins/rest/http_port")) == 8000
    assert "tcp/0.0.0.0:7447" in json.loads(conf.get_json("listen/endpoints"))


@pytest.fixture
def acl_router() -> Iterator[str]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(
        deixis_cmd(
            "router",
            "--config",
            str(ACL_DIR / "router.json5"),
            "--cfg",
            f"listen/endpoints:{json.dumps([endpoint])}",
            "--cfg",
            "transport/auth/usrpwd/dictionary_file:" + json.dumps(str(ACL_DIR / "credentials.txt")),
        ),
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()  # "deixis router ZID: listening on [...]"
        assert "listening on" in line, line + proc.stderr.read()
        yield endpoint
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _client(config: str, endpoint: str) -> zenoh.Session:
    conf = zenoh.Config.from_file(str(ACL_DIR / config))
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    return zenoh.open(conf)


def test_only_the_orchestrator_may_command_the_robot(acl_router: str) -> None:
    command_key = keys.robot_command("demo")
    pointer_key = keys.pointer_hand("demo", "cam0", "right")
    robot = _client("service.json5", acl_router)  # the robot driver: user "cell"
    camera = _client("service.json5", acl_router)
    orchestrator = _client("orchestrator.json5", acl_router)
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
        # Denied first, then an allowed put on the same link: if the command were delivered it
        # would arrive before the point.
        camera.put(command_key, b"from camera")
        camera.put(pointer_key, b"point from camera")
        assert wait_until(lambda: points == [b"point from camera"], timeout=5), points
        orchestrator.put(command_key, b"from orchestrator")
        assert wait_until(lambda: len(commands) >= 1, timeout=5), commands
        time.sleep(0.3)
        assert commands == [b"from orchestrator"]
    finally:
        for sub in subs:
            sub.undeclare()  # type: ignore[no-untyped-call]
        for session in (robot, camera, orchestrator):
            session.close()  # type: ignore[no-untyped-call]


def test_unknown_users_are_refused(acl_router: str) -> None:
    conf = zenoh.Config.from_file(str(ACL_DIR / "service.json5"))
    conf.insert_json5("connect/endpoints", json.dumps([acl_router]))
    conf.insert_json5("transport/auth/usrpwd/password", '"guessed"')
    with pytest.raises(zenoh.ZError):
        zenoh.open(conf)
    anonymous = zenoh.Config()
    anonymous.insert_json5("mode", '"client"')
    anonymous.insert_json5("connect/endpoints", json.dumps([acl_router]))
    with pytest.raises(zenoh.ZError):
        zenoh.open(anonymous)


def test_a_key_no_manifest_publishes_is_refused(acl_router: str) -> None:
    """The put rules come from the manifests (`deixis schema`): a key none of them publishes
    has no rule, so a service that starts publishing one must declare it first."""
    listener = _client("service.json5", acl_router)
    camera = _client("service.json5", acl_router)
    got: list[str] = []
    sub = listener.declare_subscriber("deixis/**", lambda s: got.append(str(s.key_expr)))
    try:
        time.sleep(0.5)  # the subscription reaches the router
        camera.put("deixis/demo/camera/cam0/undeclared", b"not in any manifest")
        camera.put(keys.camera_info("demo", "cam0"), b"in the camera's manifest")
        assert wait_until(lambda: keys.camera_info("demo", "cam0") in got, timeout=5), got
        time.sleep(0.3)
        assert got == [keys.camera_info("demo", "cam0")]
    finally:
        sub.undeclare()  # type: ignore[no-untyped-call]
        for session in (listener, camera):
            session.close()  # type: ignore[no-untyped-call]


def test_the_ros2_graph_of_domain_0_passes_the_acl(acl_router: str) -> None:
    """`deixis run ros2` behind the ACL router (user "cell"): its topic puts and its graph
    tokens reach a ROS 2 side of domain 0 (the rule `deixis schema` renders)."""
    ros_side = _client("service.json5", acl_router)
    node = _client("service.json5", acl_router)
    data: list[str] = []
    tokens: list[str] = []
    topic = "0/deixis/pointed/right/camera/geometry_msgs::msg::dds_::PointStamped_/RIHS01_x"
    token = "@ros2_lv/0/zid/0/0/NN/%/%/deixis"
    subs = [
        ros_side.declare_subscriber("0/**", lambda s: data.append(str(s.key_expr))),
        ros_side.liveliness().declare_subscriber(
            "@ros2_lv/0/**", lambda s: tokens.append(str(s.key_expr))
        ),
    ]
    declared = []
    try:
        time.sleep(0.5)  # the subscriptions reach the router
        declared.append(node.liveliness().declare_token(token))
        node.put(topic, b"cdr")
        assert wait_until(lambda: data == [topic] and tokens == [token], timeout=5), (data, tokens)
    finally:
        for entity in [*declared, *subs]:
            entity.undeclare()  # type: ignore[no-untyped-call]
        for session in (ros_side, node):
            session.close()  # type: ignore[no-untyped-call]
