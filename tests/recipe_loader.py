"""``load_recipe(name)``: the module of ``recipes/<name>.py``, for tests of the recipes (they are
scripts, not a package, so they are loaded from their files)."""

import importlib.util
from pathlib import Path

RECIPES = Path(__file__).resolve().parents[1] / "recipes"


def load_recipe(name: str):
    spec = importlib.util.spec_from_file_location(name, RECIPES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
