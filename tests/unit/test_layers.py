"""The product apart from the lab, checked where import-linter cannot look: what `deixis run`
really imports at run time, the lab extra in pyproject.toml, and the tests' own imports."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import tomllib

import pytest

from cli.lab_extra import LAB_PACKAGES
from cli.ros2_extra import ROS2_PACKAGES
from cli.view_extra import PIP_NAMES, VIEW_PACKAGES
from services.registry import SERVICES
from tests.helpers.paths import ROOT

#: What `deixis run NAME` does before the service starts: only the `run` command's parser and
#: module (cli.main imports no other command), then the service's body.
RUN_IMPORTS = """
import importlib, json, sys
from cli.main import BY_NAME, build_parser
args = build_parser(full=False, only="run").parse_args(["run", sys.argv[1]])
importlib.import_module(BY_NAME[args.command].module)
from services.registry import SERVICES, service_body
service_body(args.service)
print(json.dumps({"service_loaded": SERVICES[args.service] in sys.modules,
                  "modules": sorted(sys.modules)}))
"""


@pytest.mark.parametrize("service", sorted(SERVICES))
def test_deixis_run_imports_no_lab_module(service: str) -> None:
    result = subprocess.run(
        [sys.executable, "-c", RUN_IMPORTS, service],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["service_loaded"]
    roots = {m.split(".")[0] for m in report["modules"]}
    assert "lab" not in roots
    assert not roots & set(LAB_PACKAGES), sorted(roots & set(LAB_PACKAGES))
    other_commands = {m for m in report["modules"] if m.startswith("cli.")} - {
        "cli.main",
        "cli.args",
        "cli.run_cmd",
    }
    assert not other_commands, sorted(other_commands)


def _names(requirements: list[str]) -> set[str]:
    out = set()
    for req in requirements:
        match = re.match(r"[A-Za-z0-9_.-]+", req)
        assert match, req
        out.add(match.group(0).lower())
    return out


def test_the_lab_extra_is_what_the_lab_commands_check_and_not_core() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]
    extras = project["optional-dependencies"]
    assert _names(extras["lab"]) == set(LAB_PACKAGES)
    assert not _names(project["dependencies"]) & set(LAB_PACKAGES)
    assert any("lab" in req for req in extras["all"]), extras["all"]


def _imports(path: str) -> list[str]:
    tree = ast.parse((ROOT / path).read_text("utf-8"))
    out: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.append(node.module)
        elif isinstance(node, ast.Import):
            out.extend(a.name for a in node.names)
    return out


def test_tests_share_helpers_only_through_tests_helpers() -> None:
    """A test module or conftest imported by name runs twice and hides what it shares."""
    wrong = []
    for path in sorted((ROOT / "tests").rglob("*.py")):
        if "node_modules" in path.parts:
            continue
        rel = str(path.relative_to(ROOT))
        for module in _imports(rel):
            root = module.split(".")[0]
            if module.startswith("tests.helpers") or root not in ("tests", "conftest"):
                if not root.startswith("test_"):
                    continue
            wrong.append(f"{rel}: {module}")
    assert not wrong, wrong


def test_the_view_extra_is_what_the_view_commands_check_and_not_core() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]
    extras = project["optional-dependencies"]
    pip_names = {PIP_NAMES.get(name, name) for name in VIEW_PACKAGES}
    assert _names(extras["view"]) == pip_names
    assert not _names(project["dependencies"]) & pip_names
    assert any("view" in req for req in extras["all"]), extras["all"]


def test_the_ros2_extra_is_what_deixis_run_ros2_checks_and_not_core() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]
    extras = project["optional-dependencies"]
    assert _names(extras["ros2"]) == set(ROS2_PACKAGES)
    assert not _names(project["dependencies"]) & set(ROS2_PACKAGES)
    assert any("ros2" in req for req in extras["all"]), extras["all"]


def test_deixis_run_ros2_without_rosbags_says_how_to_install_it() -> None:
    """rosbags hidden from the import system: one line naming the extra, exit 2."""
    hide = (
        "import importlib.util, sys\n"
        "real = importlib.util.find_spec\n"
        "importlib.util.find_spec = lambda name, *a: None if name == 'rosbags' else real(name, *a)\n"
        "from cli.main import main\n"
        "sys.exit(main(['run', 'ros2']))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", hide], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 2, result.stderr
    assert "pip install 'deixis[ros2]'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
