"""`deixis install-units`: the systemd units of deploy/systemd/, with this installation's paths.

The files in deploy/systemd/ are real units written for `/opt/deixis/venv` and `/etc/deixis`;
installing rewrites those paths (and the user) so the units start the `deixis` that ran this
command, wherever its venv lives.
"""

from __future__ import annotations

import argparse
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

#: The paths the unit files in deploy/systemd/ are written with.
TEMPLATE_EXE = "/opt/deixis/venv/bin/deixis"
TEMPLATE_ETC = "/etc/deixis"
TEMPLATE_USER = "deixis"
DEFAULT_PREFIX = "/etc/systemd/system"
UNITS_DIR = Path(__file__).resolve().parents[1] / "deploy" / "systemd"
#: Where ProtectHome=yes would hide the executable.
_HOME_ROOTS = ("/home/", "/root/", "/run/user/")


class UnitsError(Exception):
    """Nothing sensible to install (no unit files next to this source tree)."""


@dataclass(frozen=True)
class Paths:
    exe: str
    etc: str
    user: str


def deixis_executable() -> str:
    """The `deixis` script of the running interpreter's installation (the venv's bin/)."""
    script = Path(sysconfig.get_path("scripts")) / "deixis"
    if script.is_file():
        return str(script)
    # An interpreter without the console script (rare): run the module with it instead.
    return f"{sys.executable} -m cli.main"


def unit_files(source: Path = UNITS_DIR) -> list[Path]:
    files = sorted([*source.glob("*.service"), *source.glob("*.target")])
    if not files:
        raise UnitsError(
            f"no unit files in {source}: install-units runs from a deixis source checkout"
        )
    return files


def render(text: str, paths: Paths) -> str:
    """One unit with the installation's paths; ProtectHome relaxed for a venv under a home."""
    out = text.replace(TEMPLATE_EXE, paths.exe).replace(TEMPLATE_ETC, paths.etc)
    out = out.replace(f"User={TEMPLATE_USER}\n", f"User={paths.user}\n")
    out = out.replace(f"Group={TEMPLATE_USER}\n", f"Group={paths.user}\n")
    if paths.exe.startswith(_HOME_ROOTS):
        out = out.replace("ProtectHome=yes\n", "ProtectHome=read-only\n")
    return out


def install(prefix: Path, paths: Paths, source: Path = UNITS_DIR) -> list[Path]:
    prefix.mkdir(parents=True, exist_ok=True)
    written = []
    for unit in unit_files(source):
        target = prefix / unit.name
        target.write_text(render(unit.read_text(encoding="utf-8"), paths), encoding="utf-8")
        written.append(target)
    return written


def run_install_units(args: argparse.Namespace) -> int:
    paths = Paths(exe=args.exe or deixis_executable(), etc=args.etc.rstrip("/"), user=args.user)
    try:
        written = install(Path(args.prefix), paths)
    except (UnitsError, OSError) as exc:
        print(f"deixis: {exc}", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    print(
        f"\nNext: create user {paths.user} (useradd --system --groups video,plugdev "
        f"{paths.user}), copy deploy/systemd/deixis.env to {paths.etc}/deixis.env and point it "
        f"at your cell file and Zenoh config, then\n  systemctl daemon-reload\n"
        "  systemctl enable --now deixis.target deixis-camera.service ...  "
        "(the services this PC runs)",
        file=sys.stderr,
    )
    return 0


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("--prefix", default="/etc/systemd/system", help="directory to write them to")
    p.add_argument("--etc", default="/etc/deixis", help="where deixis.env and configs live")
    p.add_argument("--user", default="deixis", help="the user the services run as")
    p.add_argument("--exe", default=None, help="deixis executable (default: this venv's)")


def run(_: None, args: argparse.Namespace) -> int:
    return run_install_units(args)
