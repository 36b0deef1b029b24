"""The package's shape: a domain is a plug-in, and importing tamprl changes nothing
process-wide."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "tamprl"
DOMAINS = sorted(p.name for p in (PACKAGE / "domains").iterdir() if p.is_dir() and (p / "__init__.py").exists())
REGISTRY = PACKAGE / "domains" / "__init__.py"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """Every module ``path`` imports, at any depth (inside functions too), resolved."""
    tree = ast.parse(path.read_text(), str(path))
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            out += [(node.lineno, f"{base}.{a.name}" if base else a.name) for a in node.names]
    return out


def _owner(path: Path) -> str | None:
    """The domain folder ``path`` belongs to, or None for generic code."""
    rel = path.relative_to(PACKAGE).parts
    return rel[1] if len(rel) > 2 and rel[0] == "domains" else None


def _non_docstring_strings(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), str(path))
    docstrings = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docstrings.add(id(first.value))
    return [(n.lineno, n.value) for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docstrings]


def test_there_is_a_domain_folder_to_check():
    assert "pickplace2d" in DOMAINS


def test_no_module_outside_a_domain_folder_imports_it():
    leaks = []
    for path in sorted(PACKAGE.rglob("*.py")):
        owner = _owner(path)
        for line, name in _imports(path):
            parts = name.split(".")
            if len(parts) >= 3 and parts[:2] == ["tamprl", "domains"] and parts[2] in DOMAINS and parts[2] != owner:
                leaks.append(f"{path.relative_to(PACKAGE.parent)}:{line} imports {name}")
    assert not leaks, "generic code imports a domain folder (talk to the Domain protocol instead):\n" + "\n".join(leaks)


def test_generic_code_names_no_domain_outside_docstrings():
    """Only the registry may name a domain (as the import path it resolves lazily)."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if _owner(path) is not None or path == REGISTRY:
            continue
        for line, text in _non_docstring_strings(path):
            if any(d in text for d in DOMAINS):
                found.append(f"{path.relative_to(PACKAGE.parent)}:{line}: {text[:80]!r}")
    assert not found, "\n".join(found)


def test_domains_sit_above_the_generic_layers_they_plug_into():
    """A domain folder imports generic layers (it plugs into them); the import graph
    among generic modules never reaches a domain."""
    pickplace = [name for path in (PACKAGE / "domains" / "pickplace2d").rglob("*.py") for _, name in _imports(path)]
    assert any(n.startswith("tamprl.tamp") or n.startswith("tamprl.motion") for n in pickplace)


def test_importing_tamprl_changes_nothing_process_wide():
    """No MUJOCO_GL, no warning filters, no matplotlib backend set by importing any
    tamprl module (the command sets what it needs where it starts)."""
    modules = sorted(_module_name(p) for p in PACKAGE.rglob("*.py") if p.name != "__main__.py")
    code = f"""
import os, sys, warnings
os.environ.pop("MUJOCO_GL", None); os.environ.pop("PYOPENGL_PLATFORM", None); os.environ.pop("MPLBACKEND", None)
import numpy, scipy.sparse, torch, tensordict, torchrl, torchrl.envs, mujoco, matplotlib, yaml, ray, qpsolvers  # theirs first
import importlib
before = list(warnings.filters)
backend = matplotlib.get_backend()
for name in {modules!r}:
    importlib.import_module(name)
assert "MUJOCO_GL" not in os.environ, "MUJOCO_GL set on import"
assert "PYOPENGL_PLATFORM" not in os.environ, "PYOPENGL_PLATFORM set on import"
assert list(warnings.filters) == before, [f for f in warnings.filters if f not in before]
assert matplotlib.get_backend() == backend, matplotlib.get_backend()
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=240)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-3000:]
