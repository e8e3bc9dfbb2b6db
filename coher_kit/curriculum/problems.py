"""A problem found in a curriculum file, printed as `FILE:LINE: yaml.path: message`."""

from __future__ import annotations

import dataclasses
import json
import re
from typing import Literal

Severity = Literal["error", "warning"]


@dataclasses.dataclass(frozen=True)
class Problem:
    file: str
    line: int  # 1-based
    column: int  # 1-based
    path: str  # YAML path such as stages[2].add[0].size_m; "<file>" / "<root>" for the whole file
    message: str
    severity: Severity = "error"

    def format(self) -> str:
        tag = "warning: " if self.severity == "warning" else ""
        return f"{self.file}:{self.line}: {self.path}: {tag}{one_line(self.message)}"

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


class CurriculumError(ValueError):
    """A curriculum file is invalid; `problems` holds every problem found (errors and warnings)."""

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        errors = [p for p in self.problems if p.severity == "error"]
        first = errors[0].format() if errors else "invalid curriculum"
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        super().__init__(first + more)


_PLAIN_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*$")


def one_line(text: str) -> str:
    """Control characters escaped, so one problem is always one line."""
    return re.sub(r"[\x00-\x1f\x7f]", lambda m: repr(m.group())[1:-1], text)


def path_to_str(loc: tuple) -> str:
    """('stages', 2, 'add', 0, 'size_m') -> 'stages[2].add[0].size_m'; odd keys as ["..."]."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif _PLAIN_KEY.match(str(part)):
            out += ("." if out else "") + str(part)
        else:
            out += "[" + json.dumps(str(part)) + "]"
    return out or "<root>"
