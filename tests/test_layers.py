"""Import boundaries: only viz/ imports matplotlib, only backend/ imports gtsam, only cli.py
knows the terminal (click, tqdm); inside the package, each part imports only the layers below
it (no cycles), checked on every import including those inside functions."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "hullslam"
ALLOWED = {"matplotlib": ("viz/",), "gtsam": ("backend/",), "click": ("cli.py",),
           "tqdm": ("cli.py",)}
# Lowest first. A part may import any part of a lower layer, none of its own layer but itself.
LAYERS = (
    ("__init__",),
    ("text", "types", "plugins", "trajectory", "measurements", "constraints", "geometry",
     "hull"),
    ("config",),
    ("io",),
    ("sim", "frontend", "backend"),
    ("evaluation",),
    ("viz",),
    ("pipeline",),
    ("sweep",),
    ("cli",),
)
LAYER = {part: level for level, parts in enumerate(LAYERS) for part in parts}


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


def _part(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _package_imports(path: Path) -> set[str]:
    """The parts of hullslam (top-level modules and subpackages) that ``path`` imports."""
    modules = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            modules |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            modules.add(node.module)
    parts = [m.split(".") for m in modules if m.split(".")[0] == "hullslam"]
    return {p[1] if len(p) > 1 else "__init__" for p in parts}


def test_every_part_has_a_layer():
    parts = {_part(p) for p in PACKAGE.rglob("*.py")}
    assert parts <= set(LAYER), f"parts without a layer in LAYERS: {sorted(parts - set(LAYER))}"


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")),
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_layering(path):
    part = _part(path)
    upward = sorted(d for d in _package_imports(path) - {part}
                    if LAYER.get(d, -1) >= LAYER.get(part, -1))
    assert not upward, (f"{path.relative_to(PACKAGE)} (layer {LAYER.get(part)}) imports "
                        f"{upward}, not below it")


def test_library_code_does_not_print():
    for path in PACKAGE.rglob("*.py"):
        if path.name == "cli.py":
            continue
        calls = [n for n in ast.walk(ast.parse(path.read_text()))
                 if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "print"]
        assert not calls, f"{path} prints"
