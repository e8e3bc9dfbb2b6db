"""Recipes: named partial training configs shipped with the package (coher_kit/train/recipes/*.yaml).

A recipe file holds a one-line `summary`, the `result` it measured (text, with where it comes
from) and `config`, a mapping of TrainConfig fields that applies to every method (a per-method
field such as coher_hgg_stages is ignored by the other methods). A recipe never sets runtime
fields: those come from the runtime profile. Precedence, lowest first: TrainConfig's defaults,
the recipe, the runtime profile, a --config file, explicit command-line values.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import yaml

from coher_kit.train.config import ConfigError, build_config

DEFAULT_RECIPE = "fast"
UNKNOWN_RECIPE = "--recipe: unknown recipe '{name}' (choose {known})"


@dataclass(frozen=True)
class Recipe:
    name: str
    summary: str
    result: str
    values: dict


def recipe_names() -> tuple[str, ...]:
    """The shipped recipes, the default first."""
    names = sorted(p.name.removesuffix(".yaml") for p in resources.files(__name__).iterdir()
                   if p.name.endswith(".yaml"))
    return tuple(sorted(names, key=lambda n: n != DEFAULT_RECIPE))


def load_recipe(name: str) -> Recipe:
    """The recipe `name`. Raises ConfigError for an unknown name or a recipe that is not a valid
    partial config (a packaging error, tested for every shipped recipe)."""
    from coher_kit.train.runtime import RUNTIME_FIELDS

    if name not in recipe_names():
        raise ConfigError(UNKNOWN_RECIPE.format(name=name, known=" or ".join(recipe_names())))
    source = f"recipe {name}"
    data = yaml.safe_load(resources.files(__name__).joinpath(f"{name}.yaml").read_text())
    values = dict(data.get("config") or {})
    runtime = sorted(set(values) & set(RUNTIME_FIELDS))
    if runtime:
        raise ConfigError(f"{source}: sets runtime fields ({', '.join(runtime)}); those belong to a runtime profile")
    build_config(values, source)  # keys and values are checked here
    return Recipe(name, str(data["summary"]), str(data["result"]), values)
