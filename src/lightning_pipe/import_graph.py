"""The package's own import graph, read from the source with :mod:`ast` (nothing is imported).

Two users need the same answer to "which of our modules does this code use?": the
workflow's code versions (a stage reruns when any module it imports changes, and only
then) and the layer test (no stage imports a sibling outside the data's direction). Both
must see every import, including the ones made inside functions to keep the CLI fast, so
the graph is read from the syntax tree rather than from ``sys.modules``.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable
from pathlib import Path

PACKAGE = "lightning_pipe"
PACKAGE_ROOT = Path(__file__).resolve().parent


def module_name(path: Path, root: Path = PACKAGE_ROOT) -> str:
    """``root/policy/data.py`` -> ``lightning_pipe.policy.data``; a package's ``__init__`` is the package."""
    parts = list(path.resolve().relative_to(root).with_suffix("").parts)
    if parts and parts[-1] == "__init__":
        parts.pop()
    return ".".join([PACKAGE, *parts])


def module_path(name: str, root: Path = PACKAGE_ROOT) -> Path | None:
    """The file of module ``name`` (``lightning_pipe.x.y``) under ``root``, or None if none."""
    if name != PACKAGE and not name.startswith(PACKAGE + "."):
        return None
    rel = name.split(".")[1:]
    package = root.joinpath(*rel, "__init__.py")
    if package.is_file():
        return package
    if rel:
        module = root.joinpath(*rel[:-1], rel[-1] + ".py")
        if module.is_file():
            return module
    return None


def imported_modules(path: Path, root: Path = PACKAGE_ROOT) -> set[str]:
    """Every ``lightning_pipe`` module that ``path`` imports, anywhere in the file.

    ``from lightning_pipe.x import y`` names ``lightning_pipe.x.y`` where that is a module
    (a submodule import), else ``lightning_pipe.x``. Relative imports are resolved against
    the file's package.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    own = module_name(path, root)
    package = own if path.name == "__init__.py" else own.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.add(target)
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if module_path(sub, root) is not None:
                    found.add(sub)
    return {m for m in found if m == PACKAGE or m.startswith(PACKAGE + ".")}


def _with_parents(name: str) -> list[str]:
    """Importing ``a.b.c`` runs ``a/__init__``, ``a.b/__init__`` and ``a.b.c``."""
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts) + 1)]


def import_closure(roots: Iterable[str], root: Path = PACKAGE_ROOT) -> list[Path]:
    """The files of ``roots`` (module names) and of every package module they import,
    transitively, sorted. A root that names a package brings all of its modules."""
    todo: list[str] = []
    for name in roots:
        path = module_path(name, root)
        if path is None:
            raise FileNotFoundError(f"no module {name} under {root}")
        todo.append(name)
        if path.name == "__init__.py":
            todo += [module_name(p, root) for p in sorted(path.parent.rglob("*.py"))]
    seen: dict[str, Path] = {}
    while todo:
        for name in _with_parents(todo.pop()):
            if name in seen:
                continue
            path = module_path(name, root)
            if path is None:
                continue  # an attribute imported from a module, not a module of its own
            seen[name] = path
            todo.extend(imported_modules(path, root))
    return sorted(set(seen.values()))


def package_data(files: Iterable[Path]) -> list[Path]:
    """Non-Python files that sit beside the ``__init__.py`` files among ``files`` (a table of
    constants), or in a data folder there that is no package (``schemas/``, the config
    schema that holds every default): code reads them, so they belong to the code's version."""
    def data(p: Path) -> bool:
        return p.is_file() and p.suffix not in (".py", ".pyc") and p.name != "py.typed"

    out: set[Path] = set()
    for f in files:
        if f.name == "__init__.py":
            for p in f.parent.iterdir():
                if data(p):
                    out.add(p)
                elif p.is_dir() and p.name != "__pycache__" and not (p / "__init__.py").exists():
                    out.update(q for q in p.rglob("*") if data(q) and "__pycache__" not in q.parts)
    return sorted(out)
