"""Layering and import cycles, checked on the source with ``ast`` (docs/DESIGN.md §1).

Every ``import`` statement counts, the lazy ones inside functions included: a lazy import hides a
dependency from the import-time graph but not from the design.

* ``sacfae.envs`` and ``sacfae.modules`` are libraries: they import nothing from the training side
  (any other ``sacfae.*`` module).
* No module of the package reaches itself again through a chain of imports.
"""

from __future__ import annotations

import ast
import pathlib


ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = {"sacfae": ROOT / "sacfae", "sacfae.envs": ROOT / "envs", "sacfae.modules": ROOT / "modules"}
LIBRARIES = ("sacfae.envs", "sacfae.modules")



def _module_name(path: pathlib.Path) -> str:
    for package, folder in sorted(PACKAGES.items(), key=lambda kv: -len(kv[0])):
        if path.is_relative_to(folder):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            return ".".join([package, *parts])
    raise ValueError(path)


def _modules() -> dict[str, pathlib.Path]:
    found = {}
    for package, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            name = _module_name(path)
            if package == "sacfae" and (name.startswith("sacfae.envs") or name.startswith("sacfae.modules")):
                continue  # (the sub-packages live in their own folders)
            found[name] = path
    return found


MODULES = _modules()


def imports_of(name: str) -> dict[str, int]:
    """The package's modules ``name`` imports anywhere in its source, with a line number each."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: dict[str, int] = {}
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in MODULES]
            # ``from . import render`` depends on the submodule, not on the package's __init__
            targets = subs if len(subs) == len(node.names) else [module, *subs]
        else:
            continue
        for target in targets:
            while target and target not in MODULES:  # ``import sacfae.envs.render.x`` -> known prefix
                target = target.rpartition(".")[0]
            if target and target != name:
                out.setdefault(target, node.lineno)
    return out


def _library(name: str) -> str | None:
    return next((lib for lib in LIBRARIES if name == lib or name.startswith(lib + ".")), None)


def test_envs_and_modules_import_nothing_from_the_training_side():
    bad = []
    for name in MODULES:
        lib = _library(name)
        if lib is None:
            continue
        bad += [f"{name} (line {line}) imports {target}" for target, line in imports_of(name).items()
                if _library(target) is None]
    assert not bad, bad


def _cycles() -> list[frozenset[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    graph = {name: set(imports_of(name)) for name in MODULES}
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(frozenset(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle():
    unexpected = [sorted(c) for c in _cycles()]
    assert not unexpected, f"import cycles (lazy imports included): {unexpected}"


def test_the_checker_sees_lazy_and_relative_imports():
    assert "sacfae.envs.render" in imports_of("sacfae.envs.scene")          # from . import render
    assert "sacfae.envs.navigation" in imports_of("sacfae.envs.gym_adapter")  # lazy, inside __init__
    assert "sacfae.collect_ray" in imports_of("sacfae.builders")            # lazy, inside a function


def test_the_trainer_knows_collectors_only_through_the_builder():
    """The builder picks the collector (``collect.backend``); the trainer uses the ``Collector``
    protocol and imports neither implementation, so a third backend changes no trainer code."""
    imported = imports_of("sacfae.trainer")
    assert "sacfae.builders" in imported
    assert not {"sacfae.collect", "sacfae.collect_ray"} & set(imported), imported
