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


def _package_of(path: Path) -> list[str]:
    """The dotted package a file's relative imports start from, e.g. lab/nts/cli.py -> lab.nts."""
    try:
        rel = path.resolve().relative_to(LAB.parent)
    except ValueError:
        return ["lab"]  # a file outside the tree (the detector's own test) reads as top level
    return list(rel.parent.parts)


def _lab_modules(path: Path, package: list[str] | None = None) -> set[str]:
    """Every lab module a file imports, as dotted names: ``import lab.x``, ``from lab.x import
    y``, ``from lab import x`` (-> lab.x), relative imports, and ``import_module("lab.x")``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = package or _package_of(path)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = base + (node.module.split(".") if node.module else [])
            if not node.module or module == ["lab"]:  # `from lab import x`, `from .. import x`
                found.update(".".join(module + [a.name]) for a in node.names)
            else:
                found.add(".".join(module))
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            found.add(node.args[0].value)
    return {m for m in found if m.split(".")[0] == "lab" and m != "lab"}


def _lab_imports(path: Path) -> set[str]:
    """The lab packages (first level below lab) a file imports."""
    return {m.split(".")[1] for m in _lab_modules(path)}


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


def test_detector_sees_every_spelling_of_an_import(tmp_path):
    p = tmp_path / "x.py"
    p.write_text(
        "from lab import server, __version__\n"
        "import importlib\n"
        "def f():\n"
        "    return importlib.import_module('lab.session.session')\n"
    )
    assert _lab_imports(p) == {"server", "__version__", "session"}
    # relative imports resolve against the file's own package
    p.write_text("from .. import server\nfrom ..session import Session\nfrom . import config\n")
    assert _lab_modules(p, package=["lab", "nts"]) == {
        "lab.server",
        "lab.session",
        "lab.nts.config",
    }
    assert _package_of(LAB / "nts" / "cli.py") == ["lab", "nts"]


def test_no_module_imports_the_cli_dispatcher():
    # subcommand modules are loaded by lab.cli; they take CLIError from the leaf lab.cli_errors
    bad = [
        str(path.relative_to(LAB.parent))
        for path in sorted(LAB.rglob("*.py"))
        if path != LAB / "cli.py" and "lab.cli" in _lab_modules(path)
    ]
    assert not bad, f"these import lab.cli: {bad}"
