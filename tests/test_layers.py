"""The architecture holds: four rings in their folders, a core that names no built-in plugin, and no
long function without a reason (the import direction itself is import-linter's, in ``make lint``)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "framework" / "usvlab"
RINGS = ("contract", "sim", "study", "app")
#: Kinds of the built-in plugins: the core may name them only in its table of defaults.
BUILTIN_KINDS = {
    "pvo", "vo", "sbg_srf", "fossen3dof", "pd", "los", "constant_velocity", "reactive", "core", "colregs", "colreg",
    "random_encounters", "cpa_at_onset", "efficiency", "control_effort", "initial_geometry", "local", "dask",
    "ground_truth", "ais", "radar", "kalman",
}  # fmt: skip
MAX_LINES = 60


def _sources(*folders: Path) -> list[Path]:
    return sorted(p for f in folders for p in f.rglob("*.py") if "__pycache__" not in p.parts)


#: Modules at the package's top besides ``__init__``: short public names that only re-export the app ring
#: (``usvlab.marl.parallel_env``, as PettingZoo environments are named).
SHORTCUTS = {"marl.py": "usvlab.app.marl"}


def test_every_framework_module_lives_in_a_ring():
    loose = [p.name for p in PACKAGE.glob("*.py") if p.name != "__init__.py" and p.name not in SHORTCUTS]
    assert loose == [], f"modules outside the rings {RINGS}: {loose}"
    for name, target in SHORTCUTS.items():
        tree = ast.parse((PACKAGE / name).read_text())
        imports = [n for n in tree.body if isinstance(n, ast.ImportFrom)]
        code = [n for n in tree.body if not isinstance(n, ast.ImportFrom | ast.Expr | ast.Assign)]
        assert code == [], f"{name} only re-exports {target}"
        assert {f"usvlab.{n.module}" for n in imports if n.level == 1} == {target}, f"{name} imports only {target}"
    assert sorted(p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__") == sorted(RINGS)


def test_the_core_names_no_built_in_plugin():
    found = []
    for path in _sources(PACKAGE):
        if path.name == "defaults.py":
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom | ast.Import):
                names = [node.module or ""] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
                found += [f"{path.name}: imports {n}" for n in names if n.startswith("usvlab_")]
            if isinstance(node, ast.Constant) and node.value in BUILTIN_KINDS:
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}: {node.value!r}")
    assert found == [], "name them in usvlab.contract.defaults instead:\n" + "\n".join(found)


def test_no_function_is_longer_than_60_lines_without_a_comment_saying_why():
    long = []
    for path in _sources(PACKAGE, ROOT / "plugins"):
        src = path.read_text().split("\n")
        for node in ast.walk(ast.parse("\n".join(src))):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            body = node.body
            has_doc = isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant)
            start = body[0].end_lineno if has_doc else node.lineno
            if node.end_lineno - start > MAX_LINES and not src[start].strip().startswith("# long:"):
                long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({node.end_lineno - start} lines)")
    assert long == [], "split them, or say why not in a '# long:' comment after the docstring:\n" + "\n".join(long)
