"""No private attribute of torch, torchrl, tensordict or ray anywhere in the repository
(docs/DESIGN.md §8.13): a library's underscored names change without notice between releases.

Checked on the source with ``ast`` (so strings and comments do not count), over every ``.py`` file
of the packages, recipes, benchmarks and tests:

* an underscored attribute reached from one of these libraries, however it was imported
  (``torch._foreach_lerp_``, ``nn.modules._utils``, ``from torch._C import ...``, ``from torchrl.x
  import _private``);
* an underscored attribute of a library *object* that our code is known to have reached for
  (``replay._storage``, ``loss._alpha``, ``obj.__dict__.pop(...)`` on another object's dict);
* in the tests, the env's private state (``env._state``): tests use ``env.sim_state``.

Where a library has no public way, the workaround lives in ``modules/compat.py`` (guarded, with its
reason); that file is the only permanent entry of the allow-list.
"""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
LIBRARIES = ("torch", "torchrl", "tensordict", "ray")
KNOWN_PRIVATE_ATTRIBUTES = {"_storage", "_alpha", "_cache", "_DIST_TIMEOUT", "_C", "_functorch", "_dynamo",
                            "_foreach_lerp_", "_modules", "_parameters", "_buffers", "_forward_hooks"}
TEST_ONLY_PRIVATE_ATTRIBUTES = {"_state"}

ALLOWED = {
    "modules/compat.py": "the one compatibility module: each entry guarded and explained",
}


def _sources():
    for folder in ("sacfae", "envs", "modules", "recipes", "benchmarks", "tests"):
        yield from sorted((ROOT / folder).rglob("*.py"))


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _library_aliases(tree: ast.AST) -> set[str]:
    """Local names bound to one of the libraries or to something imported from them."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] in LIBRARIES:
                    names.add(a.asname or a.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] in LIBRARIES:
                names.update(a.asname or a.name for a in node.names)
    return names


def _root_name(node: ast.AST) -> str | None:
    while isinstance(node, ast.Attribute):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


def private_uses(path: pathlib.Path, in_tests: bool | None = None) -> list[str]:
    """``"line: what"`` for each private library attribute ``path`` reaches."""
    tree = ast.parse(path.read_text(), filename=str(path))
    aliases = _library_aliases(tree)
    if in_tests is None:
        in_tests = path.relative_to(ROOT).parts[0] == "tests"
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] in LIBRARIES and any(_is_private(p) for p in parts):
                    found.append(f"{node.lineno}: import {a.name}")
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            parts = node.module.split(".")
            if parts[0] in LIBRARIES:
                if any(_is_private(p) for p in parts):
                    found.append(f"{node.lineno}: from {node.module} import ...")
                found += [f"{node.lineno}: from {node.module} import {a.name}" for a in node.names if _is_private(a.name)]
        elif isinstance(node, ast.Attribute):
            attr = node.attr
            if _is_private(attr) and _root_name(node.value) in aliases:
                found.append(f"{node.lineno}: {ast.unparse(node)}")
            elif attr in KNOWN_PRIVATE_ATTRIBUTES and _root_name(node.value) not in (None, "self", "cls"):
                found.append(f"{node.lineno}: {ast.unparse(node)}")
            elif attr in KNOWN_PRIVATE_ATTRIBUTES and isinstance(node.value, ast.Attribute):
                found.append(f"{node.lineno}: {ast.unparse(node)}")  # self.sac._alpha
            elif in_tests and attr in TEST_ONLY_PRIVATE_ATTRIBUTES:
                found.append(f"{node.lineno}: {ast.unparse(node)}")
            elif attr == "__dict__" and isinstance(node.value, ast.Attribute):
                found.append(f"{node.lineno}: {ast.unparse(node)}")  # another object's __dict__
    return found


def test_no_private_attribute_of_torch_torchrl_tensordict_or_ray():
    offenders = {}
    for path in _sources():
        rel = path.relative_to(ROOT).as_posix()
        if rel in ALLOWED or rel == "tests/test_private_api.py":
            continue
        uses = private_uses(path)
        if uses:
            offenders[rel] = uses
    assert not offenders, ("private library attributes (use a public API, or put a guarded workaround "
                           f"in modules/compat.py and say why): {offenders}")


def test_the_checker_catches_what_it_is_for(tmp_path):
    sample = tmp_path / "sample.py"
    code = ("import torch\nfrom torch._C import _functorch\nimport torchrl.weight_update._ray as r\n"
            "from tensordict import _td\n"
            "def f(replay, sac, env):\n"
            "    torch._foreach_lerp_([], [], 0.1)\n    n = replay._storage\n    a = sac._alpha\n"
            "    sac.loss.__dict__.pop('_cache')\n    env._state['goal']\n    return r._DIST_TIMEOUT\n")
    sample.write_text(code)
    text = "\n".join(private_uses(sample, in_tests=True))
    for needle in ("torch._C", "weight_update._ray", "_td", "torch._foreach_lerp_", "replay._storage",
                   "sac._alpha", "sac.loss.__dict__", "r._DIST_TIMEOUT", "env._state"):
        assert needle in text, (needle, text)


def test_allow_list_names_existing_files():
    for rel in ALLOWED:
        assert (ROOT / rel).is_file(), rel
