"""Recipes: named partial training configs shipped with the package (coher_kit/train/recipes/*.yaml).

A recipe file holds a one-line `summary`, the `result` it measured (text, with where it comes
from) and `config`, a mapping of TrainConfig fields that applies to every method (a per-method
field such as coher_hgg_stages is ignored by the other methods). `tasks` (optional) maps a
curriculum's task (push, pick_and_place, reach) to its own `config` and `result`: values for that
task only, over the recipe's `config`; a task's `robots` (optional) maps a curriculum's robot
(fetch, panda) to values for that task on that robot only, over the task's. A recipe never sets
runtime fields: those come from the runtime profile. Precedence, lowest first: TrainConfig's
defaults, the recipe (its task's values over its own, its robot's over the task's), the runtime
profile, a --config file, explicit command-line values.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources

import yaml

from coher_kit.robots import WORKSPACES
from coher_kit.train.config import ConfigError, build_config

DEFAULT_RECIPE = "fast"
TASKS = ("push", "pick_and_place", "reach")  # a curriculum's `task`
ROBOTS = tuple(WORKSPACES)  # a curriculum's `robot`
UNKNOWN_RECIPE = "--recipe: unknown recipe '{name}' (choose {known})"


@dataclass(frozen=True)
class Recipe:
    name: str
    summary: str
    result: str
    values: dict
    # task -> {"config": {...}, "result": "...", "robots": {robot: {"config": {...}, "result": "..."}}}
    tasks: dict = field(default_factory=dict)

    def values_for(self, task: str | None, robot: str | None = None) -> dict:
        """The recipe's values for a curriculum of `task` on `robot` (None: the recipe's own only;
        no robot: the task's values for every robot)."""
        part = self.tasks.get(task, {})
        return {**self.values, **part.get("config", {}), **part.get("robots", {}).get(robot, {}).get("config", {})}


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

    def entry(v, where: str, keys: tuple[str, ...]) -> dict:
        if not isinstance(v, dict) or not isinstance(v.get("config") or {}, dict):
            raise ConfigError(f"{source}{where}: must be a mapping with {', '.join(keys)}")
        unknown_keys = sorted(set(v) - set(keys))
        if unknown_keys:
            raise ConfigError(f"{source}{where}: unknown key '{unknown_keys[0]}' (known: {', '.join(keys)})")
        return {"config": dict(v.get("config") or {}), "result": str(v.get("result", ""))}

    tasks = {}
    for t, v in (data.get("tasks") or {}).items():
        tasks[str(t)] = entry(v, f" (task {t})", ("config", "result", "robots"))
        robots = v.get("robots") or {}
        if not isinstance(robots, dict):
            raise ConfigError(f"{source} (task {t}): robots must be a mapping of robot names")
        if robots:
            tasks[str(t)]["robots"] = {str(r): entry(rv, f" (task {t}, robot {r})", ("config", "result"))
                                       for r, rv in robots.items()}
    unknown = sorted(set(tasks) - set(TASKS))
    if unknown:
        raise ConfigError(f"{source}: tasks: unknown task '{unknown[0]}' (known: {', '.join(TASKS)})")
    parts = [("", values, {})]
    for t, v in tasks.items():
        parts.append((f" (task {t})", v["config"], {}))
        unknown = sorted(set(v.get("robots", {})) - set(ROBOTS))
        if unknown:
            raise ConfigError(f"{source} (task {t}): robots: unknown robot '{unknown[0]}' (known: {', '.join(ROBOTS)})")
        parts += [(f" (task {t}, robot {r})", rv["config"], v["config"]) for r, rv in v.get("robots", {}).items()]
    for where, part, under in parts:
        runtime = sorted(set(part) & set(RUNTIME_FIELDS))
        if runtime:
            raise ConfigError(f"{source}{where}: sets runtime fields ({', '.join(runtime)}); those belong to a "
                              "runtime profile")
        build_config({**values, **under, **part}, source + where)  # keys and values are checked here
    return Recipe(name, str(data["summary"]), str(data["result"]), values, tasks)
