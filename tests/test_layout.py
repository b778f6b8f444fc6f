"""Imports point one way: scenes <- sim/env <- nts <- session <- server; agent stands alone."""

import ast
from pathlib import Path

import pytest

LAB = Path(__file__).resolve().parent.parent / "lab"

# package -> lab packages it must never import
FORBIDDEN = {
    "scenes": {"sim", "env", "baselines", "evaluation", "agent", "nts", "session", "server"},
    "sim": {"env", "baselines", "evaluation", "agent", "nts", "session", "server"},
    "env": {"baselines", "evaluation", "agent", "nts", "session", "server"},
    "baselines": {"evaluation", "agent", "nts", "session", "server"},
    "agent": {"scenes", "sim", "env", "baselines", "evaluation", "nts", "session", "server"},
    "nts": {"session", "server"},
    "session": {"server"},
}


def _lab_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        for name in names:
            parts = name.split(".")
            if parts[0] == "lab" and len(parts) > 1:
                found.add(parts[1])
    return found


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_imports_point_one_way(package):
    pkg_dir = LAB / package
    assert pkg_dir.is_dir(), f"lab/{package} is missing"
    bad = []
    for path in sorted(pkg_dir.rglob("*.py")):
        wrong = _lab_imports(path) & FORBIDDEN[package]
        if wrong:
            bad.append(f"{path.relative_to(LAB.parent)} imports lab.{sorted(wrong)}")
    assert not bad, "\n".join(bad)


def test_forbidden_detector_sees_a_reverse_import(tmp_path):
    p = tmp_path / "x.py"
    p.write_text("from lab.server import app\nimport lab.env.exploration\n")
    assert _lab_imports(p) == {"server", "env"}
