"""Each package README says what its folder may import; the code must agree.

A README's `**May import:**` line names the first-party packages (in backticks) that the Python
files of its folder may import; sub-folders with a README of their own are judged by theirs.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIRST_PARTY = ("schemas", "settings", "services", "lab", "cli")
PACKAGE_READMES = sorted(
    p for top in FIRST_PARTY for p in (ROOT / top).rglob("README.md") if any(p.parent.glob("*.py"))
)


def _allowed(readme: Path) -> list[str]:
    match = re.search(r"^\*\*May import:\*\*(.*)$", readme.read_text(encoding="utf-8"), re.M)
    assert match, f"{readme.relative_to(ROOT)} has no '**May import:**' line"
    return re.findall(r"`([\w.]+)`", match.group(1))


def _own_files(folder: Path) -> list[Path]:
    """The folder's Python files, and its sub-folders' that have no README of their own."""
    out = []
    for path in folder.rglob("*.py"):
        parents = path.relative_to(folder).parents
        if not any((folder / p / "README.md").exists() for p in parents if str(p) != "."):
            out.append(path)
    return out


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return {m for m in found if m.split(".")[0] in FIRST_PARTY}


def _module_of(folder: Path) -> str:
    return ".".join(folder.relative_to(ROOT).parts)


def test_every_package_folder_with_code_has_a_readme() -> None:
    for top in FIRST_PARTY:
        assert (ROOT / top / "README.md").exists(), f"{top}/ has no README.md"


@pytest.mark.parametrize("readme", PACKAGE_READMES, ids=lambda p: str(p.relative_to(ROOT)))
def test_a_folder_imports_only_what_its_readme_allows(readme: Path) -> None:
    folder = readme.parent
    allowed = [*_allowed(readme), _module_of(folder)]
    bad = sorted(
        f"{path.relative_to(ROOT)} imports {module}"
        for path in _own_files(folder)
        for module in _imports(path)
        if not any(module == a or module.startswith(a + ".") for a in allowed)
    )
    assert not bad, f"{readme.relative_to(ROOT)} allows {allowed}, but:\n" + "\n".join(bad)
