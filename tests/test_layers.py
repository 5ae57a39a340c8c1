"""Import boundaries: only viz/ imports matplotlib, only backend/ imports gtsam, only cli.py
knows the terminal (click, tqdm)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "hullslam"
ALLOWED = {"matplotlib": ("viz/",), "gtsam": ("backend/",), "click": ("cli.py",),
           "tqdm": ("cli.py",)}


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")),
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_import_boundaries(path):
    rel = str(path.relative_to(PACKAGE))
    for module, places in ALLOWED.items():
        if module in _imports(path):
            assert rel.startswith(places), f"{rel} imports {module}; only {places} may"


def test_library_code_does_not_print():
    for path in PACKAGE.rglob("*.py"):
        if path.name == "cli.py":
            continue
        calls = [n for n in ast.walk(ast.parse(path.read_text()))
                 if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "print"]
        assert not calls, f"{path} prints"
