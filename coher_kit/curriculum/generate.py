"""`coher-kit curriculum generate`: a curriculum that leads to a given final environment.

The input is a curriculum file with one stage, the environment the robot must finally work in;
the output is an ordinary curriculum file whose last stage is that one, as written, and whose
earlier stages are derived from it by a strategy:

* `add`: the open table, then the obstacles one at a time (or in N - 1 groups), least blocking
  first, where "blocking" is the share of straight cube-to-goal segments through the obstacle
  (coher_kit.curriculum.blocking);
* `grow`: the open table, then every obstacle at the fractions 1/(N-1), 2/(N-1), ... of its final
  size (coher_kit.curriculum.scaling: tall ones in height, low ones in length);
* `ramp`: `add`'s order, but each obstacle enters at half its final size (grown as `grow` does)
  and reaches its full size at the next stage, while the next one enters: each of `add`'s jumps
  in difficulty split in two (docs/curriculum-generation.md).

Every generated stage has the final stage's delta and a YAML comment saying how it was derived;
every top-level key is the input's (the name gets the strategy appended, so runs of different
generated files get different run directories). Same input and options, same bytes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from coher_kit.curriculum import blocking
from coher_kit.curriculum.models import Curriculum, Obstacle, ResolvedStage
from coher_kit.curriculum.scaling import cube_half_m, growth_axis, grown, grown_all
from coher_kit.frames import world_from_table_m

STRATEGIES = ("add", "grow", "ramp")
GROW_STAGES = 4  # grow's default: the open table, 1/3, 2/3, the final stage
# `add`: obstacles whose blocked shares differ by less than this are tied and keep their order in
# the file (the Monte Carlo standard error is about 0.002 at blocking.PAIRS segments; mirror-image
# obstacles, such as the two push walls, would otherwise be ordered by sampling noise).
TIE_TOLERANCE = 0.01
SCHEMA_PREFIX = "# yaml-language-server: $schema="

ERR_STAGE_COUNT = ("{file}: stages: has {n} stages; generate takes a curriculum with exactly one stage, "
                   "the final environment")
ERR_NO_OBSTACLES = "{file}: stages[0]: the final stage has no obstacles; there is nothing to lead up to"
ERR_ADD_STAGES = "--stages: add makes 2 to {most} stages for {k} obstacle(s) (the open table, then groups of them); got {n}"
ERR_RAMP_STAGES = "--stages: ramp makes {n} stages for {k} obstacle(s) (the open table, each obstacle at half size, the final stage); got {got}"
ERR_MIN_STAGES = "--stages: a generated curriculum has at least 2 stages (the open table and the final one); got {n}"


class GenerateError(ValueError):
    """The input cannot be turned into a curriculum; one line naming the file or the option."""


class OptionError(GenerateError):
    """A bad option value (exit code 2 on the command line)."""


@dataclass(frozen=True)
class GenStage:
    """One generated stage: its name, complete obstacle list and the comment saying how."""

    name: str
    obstacles: tuple[Obstacle, ...]
    comment: str


@dataclass(frozen=True)
class Probe:
    """The fixed sample of cube-to-goal segments every estimate of one generation uses."""

    starts: np.ndarray
    goals: np.ndarray
    margin_m: float
    origin: tuple[float, float, float]

    def blocked(self, obstacles: tuple[Obstacle, ...]) -> float:
        """Share of the segments that pass through at least one of the obstacles."""
        if not obstacles:
            return 0.0
        return float(blocking.hits(obstacles, self.starts, self.goals, self.margin_m, self.origin).any(axis=0).mean())

    def each(self, obstacles: tuple[Obstacle, ...]) -> list[float]:
        return [float(r.mean()) for r in blocking.hits(obstacles, self.starts, self.goals, self.margin_m, self.origin)]


def _pct(share: float) -> str:
    return f"{100 * share:.1f}%"


def add_order(names: list[str], shares: list[float], tol: float = TIE_TOLERANCE) -> list[int]:
    """Indices from least to most blocking; within `tol` of the least left, the first in the file."""
    left = list(range(len(names)))
    order = []
    while left:
        low = min(shares[i] for i in left)
        pick = next(i for i in left if shares[i] <= low + tol)
        order.append(pick)
        left.remove(pick)
    return order


def _add(final: ResolvedStage, probe: Probe, n_stages: int | None) -> list[GenStage]:
    obs = final.obstacles
    k = len(obs)
    n = k + 1 if n_stages is None else n_stages
    if not 2 <= n <= k + 1:
        raise OptionError(ERR_ADD_STAGES.format(most=k + 1, k=k, n=n))
    shares = probe.each(obs)
    order = add_order([o.name for o in obs], shares)
    out = [GenStage("open_table", (), "open table: the final stage's obstacles all removed")]
    groups = [list(g) for g in np.array_split(np.array(order), n - 1)][:-1]  # the last group makes the final stage
    present: list[int] = []
    for group in groups:
        present += [int(i) for i in group]
        chosen = tuple(obs[i] for i in sorted(present))  # in the file's order
        added = "; ".join(f"{obs[i].name} added: blocks {_pct(shares[i])} of cube-to-goal segments" for i in group)
        name = "plus_" + "_".join(obs[int(i)].name for i in group)
        out.append(GenStage(name, chosen, f"{added} (together {_pct(probe.blocked(chosen))})"))
    last = "; ".join(f"{obs[i].name} added: blocks {_pct(shares[i])}" for i in order[len(present):])
    out.append(GenStage("", obs, f"final stage, as in the input: {last} of cube-to-goal segments "
                        f"(together {_pct(probe.blocked(obs))})"))
    return out


def _growth_comment(final: ResolvedStage, s: float, margin: float) -> str:
    axes = sorted({growth_axis(o, margin) for o in final.obstacles})
    return f"every obstacle at {100 * s:.1f}% of its final {' or '.join(axes)}"


def _grow(final: ResolvedStage, probe: Probe, n: int) -> list[GenStage]:
    out = [GenStage("open_table", (), "open table: the final stage's obstacles all removed")]
    for i in range(1, n - 1):
        s = i / (n - 1)
        obs = grown_all(final.obstacles, s, probe.margin_m)
        out.append(GenStage(f"grow_{round(100 * s)}", obs, f"{_growth_comment(final, s, probe.margin_m)}: blocks "
                            f"{_pct(probe.blocked(obs))} of cube-to-goal segments"))
    out.append(GenStage("", final.obstacles, f"final stage, as in the input: blocks {_pct(probe.blocked(final.obstacles))} "
                        "of cube-to-goal segments"))
    return out


def _ramp(final: ResolvedStage, probe: Probe, n_stages: int | None) -> list[GenStage]:
    obs, margin = final.obstacles, probe.margin_m
    k = len(obs)
    if n_stages is not None and n_stages != k + 2:
        raise OptionError(ERR_RAMP_STAGES.format(k=k, n=k + 2, got=n_stages))
    shares = probe.each(obs)
    out = [GenStage("open_table", (), "open table: the final stage's obstacles all removed")]
    full: list[int] = []
    for i in add_order([o.name for o in obs], shares):
        half = grown(obs[i], 0.5, margin)
        chosen = tuple(obs[j] if j in full else half for j in sorted(full + [i]))
        grown_note = f"; {', '.join(obs[j].name for j in full[-1:])} now at full size" if full else ""
        out.append(GenStage(f"half_{obs[i].name}", chosen, f"{obs[i].name} added at half its final "
                            f"{growth_axis(obs[i], margin)} (blocks {_pct(probe.blocked((half,)))} of cube-to-goal "
                            f"segments; {_pct(shares[i])} at full size){grown_note}: together {_pct(probe.blocked(chosen))}"))
        full.append(i)
    out.append(GenStage("", obs, f"final stage, as in the input: {obs[full[-1]].name} at full size, together "
                        f"{_pct(probe.blocked(obs))} of cube-to-goal segments"))
    return out


# --- writing ------------------------------------------------------------------------------------


def _clean(value):
    """Floats rounded to 1e-6 (0.1 um: well below any MuJoCo tolerance), so the file reads well."""
    if isinstance(value, float):
        return round(value, 6) + 0.0  # + 0.0: no "-0.0"
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    return value


def _obstacle_yaml(ob: Obstacle) -> dict:
    return _clean(ob.model_dump(mode="json", exclude_defaults=True))


def _dump(data) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, allow_unicode=True, width=100)


def _indent(text: str, first: str, rest: str) -> str:
    lines = text.rstrip("\n").split("\n")
    return "\n".join([first + lines[0]] + [rest + ln for ln in lines[1:]]) + "\n"


def _schema_line(text: str, src: Path, out: Path) -> str | None:
    """The input's schema comment, its relative path re-anchored at the output's folder."""
    first = text.split("\n", 1)[0]
    if not first.startswith(SCHEMA_PREFIX):
        return None
    target = first[len(SCHEMA_PREFIX):].strip()
    if "://" in target or os.path.isabs(target):
        return first
    resolved = os.path.normpath(os.path.join(os.path.abspath(src.parent), target))
    return SCHEMA_PREFIX + Path(os.path.relpath(resolved, os.path.abspath(out.parent))).as_posix()


def _unique(name: str, taken: set[str]) -> str:
    while name in taken:
        name += "_gen"
    taken.add(name)
    return name


def render(raw: dict, text: str, src: Path, out: Path, strategy: str, stages: list[GenStage], command: str) -> str:
    """The output file: header comments, the input's top-level keys, the stages with their comments."""
    final_raw = dict(raw["stages"][0])
    if "obstacles" not in final_raw:  # `add` on a first stage adds to nothing: the same set, explicit here
        final_raw = {("obstacles" if k == "add" else k): v for k, v in final_raw.items() if k != "remove"}
    head = [line for line in (_schema_line(text, src, out),) if line]
    where = Path(os.path.relpath(os.path.abspath(src), os.path.abspath(out.parent))).as_posix()
    head += [f"# Generated by `{command}` (docs/curriculum-generation.md) from",
             f"# {where}: the stages lead up to its one stage, the last one below as written there;",
             "# each stage's comment says how it was derived."]
    top = {k: v for k, v in raw.items() if k != "stages"}
    top["name"] = f"{raw['name']}_{strategy}" if isinstance(raw.get("name"), str) else raw.get("name")
    body = [_dump(top).rstrip("\n"), "stages:"]
    taken = {str(final_raw.get("name"))}
    for i, st in enumerate(stages):
        body.append(f"  # {st.comment}")
        if i == len(stages) - 1:
            mapping = final_raw
        else:
            mapping = {"name": _unique(st.name, taken), "delta": final_raw["delta"]}
            if i == 0 and "object" in final_raw:  # the final cube's contacts from the start
                mapping["object"] = final_raw["object"]
            mapping["obstacles"] = [_obstacle_yaml(o) for o in st.obstacles]
        body.append(_indent(_dump(mapping), "  - ", "    ").rstrip("\n"))
    return "\n".join(head + body) + "\n"


# --- the whole command --------------------------------------------------------------------------


def _read_final(path: Path) -> tuple[Curriculum, dict, str]:
    """The input's curriculum, raw YAML data and text; GenerateError / CurriculumError."""
    from coher_kit.curriculum.loader import check_file
    from coher_kit.curriculum.problems import CurriculumError
    from coher_kit.curriculum.yaml_source import SourceError, read_yaml

    try:
        src = read_yaml(path)
    except SourceError as e:
        raise GenerateError(f"{path}:{e.line}: {e.message}") from None
    data = src.data
    if isinstance(data, dict) and isinstance(data.get("stages"), list) and len(data["stages"]) != 1:
        raise GenerateError(ERR_STAGE_COUNT.format(file=path, n=len(data["stages"])))
    cur, problems = check_file(path)
    if cur is None:
        raise CurriculumError(problems)
    if not cur.resolved_stages()[0].obstacles:
        raise GenerateError(ERR_NO_OBSTACLES.format(file=path))
    return cur, data, src.text


def generate_text(path: Path, out: Path, strategy: str = "add", n_stages: int | None = None,
                  seed: int = blocking.SEED) -> str:
    """The generated curriculum's text (checked by the project's validator); raises GenerateError,
    OptionError or CurriculumError."""
    if strategy not in STRATEGIES:
        raise OptionError(f"--strategy: unknown strategy '{strategy}' (choose {', '.join(STRATEGIES)})")
    if n_stages is not None and n_stages < 2:
        raise OptionError(ERR_MIN_STAGES.format(n=n_stages))
    if seed < 0:
        raise OptionError(f"--seed: must be 0 or more, got {seed}")
    cur, raw, text = _read_final(path)
    final = cur.resolved_stages()[0]
    starts, goals = blocking.sample_segments(cur, final, seed=seed)
    probe = Probe(starts, goals, cube_half_m(cur), world_from_table_m(cur.robot))
    if strategy == "grow":
        stages = _grow(final, probe, n_stages or GROW_STAGES)
    else:
        stages = (_add if strategy == "add" else _ramp)(final, probe, n_stages)
    command = "coher-kit curriculum generate --strategy " + strategy + (f" --stages {n_stages}" if n_stages else "") + (
        f" --seed {seed}" if seed != blocking.SEED else "")
    result = render(raw, text, path, out, strategy, stages, command)
    _check(result, out)
    return result


def _check(text: str, out: Path) -> None:
    """The project's own validation of the generated text (schema and geometry)."""
    import pydantic

    from coher_kit.curriculum.checks import check_curriculum

    try:
        cur = Curriculum.model_validate(yaml.safe_load(text))
    except pydantic.ValidationError as e:
        raise GenerateError(f"{out}: the generated curriculum is invalid: {e.errors()[0]['msg']}") from None
    errors = [f"{p}: {m}" for p, m, sev in check_curriculum(cur) if sev == "error"]
    if errors:
        raise GenerateError(f"{out}: the generated curriculum is invalid: {errors[0]}")


def generate(path: str | os.PathLike, out: str | os.PathLike, strategy: str = "add", n_stages: int | None = None,
             seed: int = blocking.SEED) -> Path:
    """Write the generated curriculum to `out` atomically (never over the input); returns `out`."""
    from coher_kit._fs import write_atomic

    path, out = Path(path), Path(out)
    if out.exists() and path.exists() and os.path.samefile(out, path) or out.resolve() == path.resolve():
        raise OptionError(f"--out {out}: is the input file; give the new curriculum another name")
    if out.is_dir():
        raise OptionError(f"--out {out}: is a directory; give the new curriculum's file name")
    text = generate_text(path, out, strategy, n_stages, seed)
    try:
        return write_atomic(out, text)
    except OSError as e:
        raise GenerateError(f"--out {out}: cannot write: {e.strerror or e}") from None
