"""lab.agent is generic: it imports none of the simulator, NTS, session or server packages."""

import ast
from pathlib import Path

import lab.agent

FORBIDDEN = (
    "lab.scenes",
    "lab.sim",
    "lab.env",
    "lab.nts",
    "lab.session",
    "lab.server",
    "lab.baselines",
    "lab.evaluation",
)


def test_agent_imports_nothing_downstream():
    root = Path(lab.agent.__file__).parent
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert not name.startswith(FORBIDDEN), f"{path.name} imports {name}"


def test_public_api_exported():
    for name in lab.agent.__all__:
        assert hasattr(lab.agent, name), name
