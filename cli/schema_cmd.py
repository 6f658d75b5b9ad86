"""`deixis schema`: write (or check) the JSON Schema files and golden payloads other languages
build on, and what the service manifests give: `schemas/manifest.json`, the key tables of the
service READMEs and the router's access control (`deploy/zenoh/acl/router.json5`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

from cli import manifests
from schemas.export import (
    EXAMPLES_DIR,
    JSON_DIR,
    render_all,
    render_examples,
    write_all,
    write_examples,
)


def _stale(directory: Path, rendered: Mapping[str, bytes], patterns: tuple[str, ...]) -> list[str]:
    stale = [
        name
        for name, data in rendered.items()
        if not (directory / name).is_file() or (directory / name).read_bytes() != data
    ]
    for pattern in patterns:
        stale += [p.name for p in directory.glob(pattern) if p.name not in rendered]
    return sorted(stale)


def stale_files(directory: Path = JSON_DIR) -> list[str]:
    """Names of schema files that are missing, different or no longer produced."""
    rendered = {name: text.encode("utf-8") for name, text in render_all().items()}
    return _stale(directory, rendered, ("*.json",))


def stale_examples(directory: Path = EXAMPLES_DIR) -> list[str]:
    """Names of golden payload files that are missing, different or no longer produced."""
    return _stale(directory, render_examples(), ("*.msgpack", "*.json"))


def run_schema(out: str | None, check: bool) -> int:
    """`--out DIR` puts the schemas in DIR, the golden payloads in DIR/examples, the manifest in
    DIR/manifest and the access control in DIR/acl (the READMEs stay as they are)."""
    schemas_dir = Path(out) if out else JSON_DIR
    examples_dir = schemas_dir / "examples" if out else EXAMPLES_DIR
    jobs: list[Job] = [
        ("JSON Schema", schemas_dir, stale_files, write_all),
        ("golden payloads", examples_dir, stale_examples, write_examples),
        (
            "service manifest",
            schemas_dir / "manifest" if out else manifests.SCHEMAS_DIR,
            manifests.stale_manifest,
            manifests.write_manifest,
        ),
    ]
    if out:
        jobs.append(("Zenoh access control", schemas_dir / "acl", *_ACL))
    elif manifests.ACL_DIR.is_dir():  # a source checkout (an installed package has no deploy/)
        jobs.append(("Zenoh access control", manifests.ACL_DIR, *_ACL))
    if not out:
        jobs.append(("README key table", manifests.SERVICES_DIR, *_READMES))
    try:
        return _run_jobs(jobs, check)
    except ValueError as exc:  # a manifest contradiction, a README without its table markers
        print(f"deixis schema: {exc}", file=sys.stderr)
        return 1


Job = tuple[str, Path, Callable[[Path], list[str]], Callable[[Path], list[Path]]]


def _run_jobs(jobs: list[Job], check: bool) -> int:
    if check:
        code = 0
        for what, directory, find_stale, _ in jobs:
            stale = find_stale(directory)
            if stale:
                print(f"stale {what} in {directory}: {', '.join(stale)}; run `deixis schema`")
                code = 1
            else:
                print(f"{what} in {directory} is up to date")
        return code
    for what, directory, _, write in jobs:
        try:
            paths = write(directory)
        except OSError as exc:
            print(f"deixis schema: cannot write {what} to {directory}: {exc}", file=sys.stderr)
            return 1
        print(f"wrote {len(paths)} {what} files to {directory}", file=sys.stderr)
    return 0


_ACL = (manifests.stale_acl, manifests.write_acl)
_READMES = (manifests.stale_readmes, manifests.write_readmes)


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        default=None,
        help="directory (default: schemas/json; payloads in OUT/examples, the manifest in "
        "OUT/manifest, the access control in OUT/acl)",
    )
    p.add_argument("--check", action="store_true", help="fail if the files are stale")


def run(_: None, args: argparse.Namespace) -> int:
    return run_schema(args.out, args.check)
