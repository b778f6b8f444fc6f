"""Import direction: the session never imports the server, nothing imports the server."""

from __future__ import annotations

import ast
from pathlib import Path

import lab

ROOT = Path(lab.__file__).parent


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # `from lab import nts` imports lab.nts
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def test_only_the_server_and_cli_import_lab_server():
    offenders = []
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT)
        if rel.parts[0] == "server" or rel == Path("cli.py"):
            continue
        if any(m == "lab.server" or m.startswith("lab.server.") for m in imported_modules(path)):
            offenders.append(str(rel))
    # `lab bench ui` times the page's update path, so it alone may build a LabApp.
    assert offenders in ([], ["bench/ui.py"]), offenders


def test_session_depends_only_on_lower_layers():
    allowed = (
        "lab.session",
        "lab.scenes",
        "lab.sim",
        "lab.env",
        "lab.baselines",
        "lab.nts",
        "lab.agent",
        "lab.paths",
        "lab.evaluation",  # `lab race --plot` draws with `lab eval`'s plot
        "lab.cli_errors",
        "lab.limits",  # leaf modules: the named limits, the safe archive reader
        "lab.safezip",
    )
    for path in (ROOT / "session").rglob("*.py"):
        for m in imported_modules(path):
            if m.startswith("lab"):
                assert m.startswith(allowed), f"{path.name} imports {m}"
