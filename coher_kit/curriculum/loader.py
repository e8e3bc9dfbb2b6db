"""Load a curriculum file: YAML -> schema (pydantic) -> geometry checks, every problem with its line."""

from __future__ import annotations

import difflib
import os
import re
import types
import typing
from typing import Annotated, Union

import pydantic

from coher_kit.curriculum.checks import check_curriculum
from coher_kit.curriculum.models import NAME_PATTERN, Curriculum
from coher_kit.curriculum.problems import CurriculumError, Problem, path_to_str
from coher_kit.curriculum.yaml_source import SourceError, YamlSource, read_yaml

ERR_NOT_MAPPING = "a curriculum must be a YAML mapping (key: value), got {kind}"


def _unwrap(t):
    while True:
        origin = typing.get_origin(t)
        if origin is Annotated:
            t = typing.get_args(t)[0]
        elif origin in (Union, types.UnionType):
            args = [a for a in typing.get_args(t) if a is not type(None)]
            t = args[0] if len(args) == 1 else t
            if len(args) != 1:
                return t
        else:
            return t


def _fields_at(loc: tuple) -> list[str]:
    """Field names of the model that holds the last element of loc (for key suggestions)."""
    t = Curriculum
    for part in loc[:-1]:
        t = _unwrap(t)
        if isinstance(part, str) and isinstance(t, type) and issubclass(t, pydantic.BaseModel):
            field = t.model_fields.get(part)
            if field is None:
                return []
            t = field.annotation
        elif isinstance(part, int) and typing.get_origin(t) is tuple:
            t = typing.get_args(t)[0]
        else:
            return []
    t = _unwrap(t)
    return list(t.model_fields) if isinstance(t, type) and issubclass(t, pydantic.BaseModel) else []


def _message(err: dict) -> str:
    kind, loc = err["type"], err["loc"]
    if kind == "missing" and isinstance(loc[-1], int):
        return f"too few values: item {loc[-1]} is missing"
    if kind == "missing":
        return f"missing required key '{loc[-1]}'"
    if kind == "extra_forbidden":
        valid = _fields_at(loc)
        close = difflib.get_close_matches(str(loc[-1]), valid, n=1, cutoff=0.5)
        hint = f"; did you mean '{close[0]}'?" if close else (f"; valid keys: {', '.join(valid)}" if valid else "")
        return f"unknown key '{loc[-1]}'{hint}"
    msg = err["msg"].removeprefix("Value error, ")
    if kind == "string_pattern_mismatch" and err.get("ctx", {}).get("pattern") == NAME_PATTERN:
        return (f"name {err.get('input')!r:.40} must start with a letter or _ and hold only letters, "
                "digits, _ . - (it names files and scene elements)")
    if kind == "literal_error" and isinstance(err.get("input"), str):
        options = [o.strip(" '") for o in err["ctx"]["expected"].replace(" or ", ", ").split(",")]
        close = difflib.get_close_matches(err["input"], options, n=1, cutoff=0.5)
        msg += f"; did you mean '{close[0]}'?" if close else ""
    if kind in ("finite_number", "float_type", "int_type", "string_type", "tuple_type", "model_type", "dict_type"):
        msg += f" (got {err.get('input')!r:.40})"
        msg += _yaml11_hint(err.get("input")) if kind == "float_type" else ""
    return msg


_SCIENTIFIC = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _yaml11_hint(value) -> str:
    """YAML 1.1 (PyYAML) reads 1e-3 or 1.5e3 as text: its floats need a dot and a signed exponent."""
    if not isinstance(value, str) or not _SCIENTIFIC.fullmatch(value.strip()):
        return ""
    mantissa, exponent = value.strip().lower().split("e")
    if "." not in mantissa:
        mantissa += ".0"
    elif mantissa.endswith("."):
        mantissa += "0"
    if exponent[0] not in "+-":
        exponent = "+" + exponent
    return f"; YAML reads {value.strip()} as text, write {mantissa}e{exponent}"


def _problems_from_validation(file: str, src: YamlSource, exc: pydantic.ValidationError) -> list[Problem]:
    out = []
    errors = exc.errors(include_url=False)
    for err in errors:
        loc = tuple(err["loc"])
        if err["type"] == "too_short" and any(len(o["loc"]) > len(loc) and tuple(o["loc"][: len(loc)]) == loc for o in errors):
            continue  # pydantic counts only the valid items; the item errors say what is wrong
        if err["type"] == "missing":
            line, col = src.line_of(loc[:-1])
            path = path_to_str(loc[:-1])
        else:
            line, col = src.line_of(loc, key=err["type"] == "extra_forbidden")
            path = path_to_str(loc)
        out.append(Problem(file, line, col, path, _message(err)))
    return out


def check_file(path: str | os.PathLike) -> tuple[Curriculum | None, list[Problem]]:
    """Every problem of one file (errors and warnings), and the curriculum when it has no error."""
    file = os.fspath(path)
    try:
        src = read_yaml(file)
    except SourceError as e:
        return None, [Problem(file, e.line, e.column, "<file>", e.message)]
    if not isinstance(src.data, dict):
        kind = type(src.data).__name__ if src.data is not None else "null"
        kind = {"list": "a list", "str": "a string", "int": "a number", "float": "a number"}.get(kind, kind)
        return None, [Problem(file, *src.line_of(()), "<root>", ERR_NOT_MAPPING.format(kind=kind))]
    try:
        cur = Curriculum.model_validate(src.data, context={"defer_checks": True})
    except pydantic.ValidationError as e:
        return None, sorted(_problems_from_validation(file, src, e), key=lambda p: (p.line, p.column))
    problems = [
        Problem(file, *src.line_of(_parse_path(p)), p, msg, sev) for p, msg, sev in check_curriculum(cur)
    ]
    problems.sort(key=lambda p: (p.line, p.column))
    ok = not any(p.severity == "error" for p in problems)
    return (cur if ok else None), problems


def _parse_path(path: str) -> tuple:
    """'stages[2].add[0]' -> ('stages', 2, 'add', 0)."""
    out: list = []
    for part in path.replace("[", ".[").split("."):
        if not part:
            continue
        out.append(int(part[1:-1]) if part.startswith("[") else part)
    return tuple(out)


def load_curriculum(path: str | os.PathLike) -> Curriculum:
    """Load and fully check a curriculum file; raises CurriculumError listing every error."""
    cur, problems = check_file(path)
    if cur is None:
        raise CurriculumError(problems)
    return cur
