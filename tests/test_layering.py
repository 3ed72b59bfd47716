"""The package's import graph points one way: every import between packages, inside functions
included, goes from a higher layer to a lower one (docs/architecture.md)."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "src" / "stereonav"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("__init__", "constants", "errors", "cpu", "atomic", "geometry"),  # ground: no stereonav imports but these
    ("agents", "methods", "perception"),
    ("configs", "navigation"),
    ("sim",),
    ("envs",),
    ("expert",),
    ("datasets", "policy"),
    ("evaluation", "train"),
    ("pipeline",),
    ("bench", "cli"),
)
"""Bottom to top; a package may import only packages of lower layers."""


def _package(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "stereonav":
        return None
    return parts[1] if len(parts) > 1 else "__init__"


def package_imports() -> dict[tuple[str, str], list[str]]:
    """``(importer, imported) -> ["file:line", ...]`` over every ``import`` statement of the package."""
    edges: dict[tuple[str, str], list[str]] = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG)
        src = rel.parts[0].removesuffix(".py") if len(rel.parts) > 1 or rel.stem != "__init__" else "__init__"
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                dst = _package(name)
                if dst is not None and dst != src:
                    edges.setdefault((src, dst), []).append(f"{rel}:{node.lineno}")
    return edges


def test_every_package_has_a_layer():
    packages = {p.name.removesuffix(".py") for p in PKG.iterdir()
                if (p.is_dir() and (p / "__init__.py").exists()) or p.suffix == ".py"}
    layered = {name for layer in LAYERS for name in layer}
    assert packages == layered, f"unlayered: {sorted(packages - layered)}; gone: {sorted(layered - packages)}"


def test_imports_point_down():
    rank = {name: i for i, layer in enumerate(LAYERS) for name in layer}
    upward = {f"{a} -> {b}": where for (a, b), where in package_imports().items() if rank[a] <= rank[b]}
    assert not upward, "imports that do not point down a layer:\n" + "\n".join(
        f"  {edge}: {', '.join(where)}" for edge, where in sorted(upward.items()))
