"""JSON Schema of the curriculum format, generated from the pydantic models."""

from __future__ import annotations

import json
import os
from pathlib import Path

from coher_kit._fs import write_atomic
from coher_kit.curriculum.models import Curriculum

SCHEMA_FILE = Path("schemas") / "curriculum.schema.json"
REFRESH_COMMAND = "coher-kit schema"


def default_schema_path() -> Path:
    """The checkout's schemas/curriculum.schema.json when coher-kit runs from a source checkout
    (an editable install), wherever the command is started; else SCHEMA_FILE under the current folder."""
    root = Path(__file__).resolve().parents[2]
    if (root / "pyproject.toml").is_file() and (root / "schemas").is_dir():
        return root / SCHEMA_FILE
    return SCHEMA_FILE


def schema_text() -> str:
    """The schema as stable JSON text (sorted keys, 2-space indent, trailing newline)."""
    schema = Curriculum.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["$id"] = "https://github.com/coher-kit/coher-kit/schemas/curriculum.schema.json"
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"


def write_schema(path: str | os.PathLike = SCHEMA_FILE) -> Path:
    return write_atomic(path, schema_text())


def schema_is_current(path: str | os.PathLike = SCHEMA_FILE) -> bool:
    path = Path(path)
    return path.is_file() and path.read_text(encoding="utf-8") == schema_text()
