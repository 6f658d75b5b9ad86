"""deploy/docker-compose.yml and the Dockerfile, checked without a Docker engine.

`docker compose config` (or docker-compose) resolves the file when a client is installed;
otherwise the YAML is loaded as is. Either way the same checks run on the result: services,
images, commands, networks, the router's ports, health checks and the Zenoh environment, which
must also validate as deixis settings.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest
import yaml

from services.registry import SERVICES
from settings import DEFAULT_CELL_FILE, load_settings
from tests.helpers.paths import ROOT
from tests.helpers.processes import run_deixis

COMPOSE = ROOT / "deploy" / "docker-compose.yml"
DEIXIS_SERVICES = ("camera", "pose", "pointer", "snap", "orchestrator", "view", "ros2")


def _compose_client() -> list[str] | None:
    """A compose client that works without an engine, or None."""
    candidates = []
    if shutil.which("docker"):
        candidates.append(["docker", "compose"])
    if shutil.which("docker-compose"):
        candidates.append(["docker-compose"])
    for cmd in candidates:
        try:
            ok = subprocess.run([*cmd, "version"], capture_output=True, timeout=20).returncode == 0
        except (OSError, subprocess.TimeoutExpired):
            ok = False
        if ok:
            return cmd
    return None


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    client = _compose_client()
    if client is None:
        with COMPOSE.open(encoding="utf-8") as f:
            loaded: dict[str, Any] = yaml.safe_load(f)  # anchors and merge keys resolved
        return loaded
    result = subprocess.run(
        [*client, "-f", str(COMPOSE), "config"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=COMPOSE.parent,
    )
    assert result.returncode == 0, result.stderr
    resolved: dict[str, Any] = yaml.safe_load(result.stdout)
    return resolved


def _env(service: dict[str, Any]) -> dict[str, str]:
    env = service.get("environment", {})
    if isinstance(env, list):  # KEY=VALUE form
        env = dict(item.split("=", 1) for item in env)
    return {k: str(v) for k, v in env.items()}


def _networks(service: dict[str, Any]) -> set[str]:
    nets = service.get("networks", [])
    return set(nets) if isinstance(nets, list) else set(nets or {})


def _ports(service: dict[str, Any]) -> set[int]:
    out = set()
    for port in service.get("ports", []):
        if isinstance(port, dict):  # resolved form: {target, published, ...}
            out.add(int(port["target"]))
        else:
            out.add(int(str(port).rsplit(":", 1)[-1].split("/")[0]))
    return out


def test_the_router_and_five_services(compose: dict[str, Any]) -> None:
    services = compose["services"]
    assert set(services) == {"zenohd", *DEIXIS_SERVICES}
    assert set(SERVICES) <= set(DEIXIS_SERVICES)  # every runnable service has its container
    router = services["zenohd"]
    assert router["image"].startswith("eclipse/zenoh:")
    assert {7447, 8000} <= _ports(router)
    assert "cell" in compose["networks"]
    for name, service in services.items():
        assert _networks(service) == {"cell"}, name


def test_router_config_is_mounted_from_deploy_zenoh(compose: dict[str, Any]) -> None:
    router = compose["services"]["zenohd"]
    assert router["command"][-1] == "/etc/zenoh/router.json5"
    sources = []
    for volume in router["volumes"]:
        source = volume["source"] if isinstance(volume, dict) else volume.split(":")[0]
        sources.append((COMPOSE.parent / source).resolve())
    assert (ROOT / "deploy" / "zenoh" / "router.json5").resolve() in sources
    assert all(s.exists() for s in sources), sources


@pytest.mark.parametrize("name", DEIXIS_SERVICES)
def test_service_runs_from_the_image_as_a_client_of_zenohd(
    compose: dict[str, Any], name: str
) -> None:
    service = compose["services"][name]
    assert service["image"].startswith("deixis")
    build = service["build"]
    context = build if isinstance(build, str) else build["context"]
    assert (COMPOSE.parent / context).resolve() == ROOT.resolve()
    assert service["command"] == ["run", name]
    health = service["healthcheck"]
    assert health["test"] == ["CMD", "deixis", "health", name]
    env = _env(service)
    assert json.loads(env["DEIXIS_ZENOH__CONNECT"]) == ["tcp/zenohd:7447"]
    # The environment is valid deixis settings (with the image's cell file, the demo cell).
    settings = load_settings(DEFAULT_CELL_FILE, environ=env)
    assert settings.zenoh.mode == "client"
    assert settings.zenoh.connect == ["tcp/zenohd:7447"]
    assert settings.zenoh.multicast_scouting is False
    assert settings.zenoh.listen == []


def test_a_missing_cell_file_stops_the_service_with_its_path(compose: dict[str, Any]) -> None:
    """The compose service's own command and environment, outside the image: no cell file."""
    service = compose["services"]["pointer"]
    env = _env(service)
    cell = Path(env["DEIXIS_CELL"])
    if cell.exists():
        pytest.skip(f"{cell} exists on this machine")
    result = run_deixis(*service["command"], env={"PATH": "/usr/bin:/bin", **env}, timeout=60)
    assert result.returncode == 2, result.stderr
    assert f"cell file {cell} does not exist" in result.stderr


def test_dockerfile_slim_python_bundled_model_non_root() -> None:
    lines = [
        line.strip()
        for line in (ROOT / "Dockerfile").read_text("utf-8").splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    base = next(line for line in lines if line.startswith("FROM "))
    assert base.startswith("FROM python:3.11-slim")
    users = [line.split()[1] for line in lines if line.startswith("USER ")]
    assert users and users[-1] not in ("root", "0")
    assert any(line.startswith("ENTRYPOINT") and "deixis" in line for line in lines)
    text = "\n".join(lines)
    assert "movenet_multipose_lightning.onnx" in text  # the build checks the bundled model
    assert (ROOT / "services" / "pose" / "models" / "movenet_multipose_lightning.onnx").is_file()
    ignore = (ROOT / ".dockerignore").read_text("utf-8")
    assert "!services/" in ignore and "!schemas/" in ignore
