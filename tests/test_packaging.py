"""A wheel of this project holds every package of its source tree.

``pip install -e .`` (the README's line) finds a missing subpackage through the source tree, so
only a plain ``pip install .`` shows one: on the GPU machine (2026-12-22) the installed
``sacfae`` lacked ``sacfae.planners`` and three test files failed to import. This checks the
``[tool.setuptools]`` list against the folders themselves, and that the list names nothing
that is not a package.
"""

from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parents[1]
SETUPTOOLS = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def source_packages() -> set[str]:
    """Dotted names of every folder with an ``__init__.py`` under each ``package-dir`` root."""
    found = set()
    for name, folder in SETUPTOOLS["package-dir"].items():
        root = ROOT / folder
        for init in root.rglob("__init__.py"):
            if "__pycache__" in init.parts:
                continue
            rel = init.parent.relative_to(root).parts
            found.add(".".join((name, *rel)))
    return found


def test_every_source_package_is_in_the_wheel():
    listed = set(SETUPTOOLS["packages"])
    missing = sorted(source_packages() - listed)
    assert not missing, f"pyproject.toml [tool.setuptools] packages lacks {missing}: a wheel would leave them out"


def test_every_listed_package_is_a_source_package():
    listed = set(SETUPTOOLS["packages"])
    assert listed <= source_packages(), sorted(listed - source_packages())
    assert "sacfae.planners" in listed  # the one that was missing
