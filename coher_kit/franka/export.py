"""`export-franka` and `import-franka` as library functions (the CLI only parses and prints).

Output of an export, under DIR:
    layout.json, layout.csv        every item in the Franka base frame (see coher_kit.franka.layout)
    sheet.svg, sheet.pdf           the printable measurement sheet
    meshes/<item>.stl, scene.stl, scene.glb
    moveit/<scene>.scene, collision_objects.yaml
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import pydantic

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.franka._io import select_stage, sha256_of, write_atomic
from coher_kit.franka.importer import DEFAULT_TOLERANCE_M, LayoutImportError, curriculum_yaml, import_layout
from coher_kit.franka.layout import LayoutDoc, build_layout, layout_files, read_layout, write_layout
from coher_kit.franka.mounting import DEFAULT_MOUNTING, WARN_MOUNT_DIFFERS, Mounting, curriculum_mounting

ERR_LAYOUT_JSON = "{path}:{line}: not valid JSON: {msg}"
ERR_LAYOUT_FIELD = "{path}: {where}: {msg}"
ERR_LAYOUT_READ = "{path}: cannot read: {msg}"


@dataclasses.dataclass(frozen=True)
class ExportResult:
    layout: LayoutDoc
    files: tuple[Path, ...]

    @property
    def warnings(self) -> tuple[str, ...]:
        return self.layout.warnings

    @property
    def notes(self) -> tuple[str, ...]:
        return self.layout.notes


def export_franka(
    curriculum_path: str | os.PathLike, stage: str | int | None, out_dir: str | os.PathLike,
    mount: Mounting | None = None,
) -> ExportResult:
    """Write every export artefact of one stage into out_dir (raises CurriculumError / StageError).

    mount None: the curriculum's own mounting (`robot: panda`: where its scenes put the base), else
    the authors' set-up (DEFAULT_MOUNTING). A given mount that differs from a Panda curriculum's own
    is used, with a warning in the layout.
    """
    cur = load_curriculum(curriculum_path)
    st = select_stage(cur, stage)
    trained = curriculum_mounting(cur.robot)
    if mount is None:
        mount = trained or DEFAULT_MOUNTING
    doc = build_layout(cur, st, mount, os.fspath(curriculum_path), sha256_of(curriculum_path))
    if trained is not None and mount != trained:
        warn = WARN_MOUNT_DIFFERS.format(given=mount.as_mount_string(), name=cur.name, trained=trained.as_mount_string())
        doc = doc.model_copy(update={"warnings": (*doc.warnings, warn)})
    out = Path(out_dir)
    before = _previous_export(out)
    files = [p for _, write, sub in _parts() for p in write(doc, out / sub)]
    # the files of an earlier export into DIR that this one does not write (an obstacle's mesh, the
    # .scene of another stage) go: a folder never mixes two layouts
    for stale in sorted(before - set(files)):
        stale.unlink(missing_ok=True)
    return ExportResult(doc, tuple(files))


def _parts():
    """(files, writer, sub-folder) of each part of an export; `files` names what `writer` writes."""
    from coher_kit.franka.meshes import mesh_files, write_meshes
    from coher_kit.franka.moveit import moveit_files, write_moveit
    from coher_kit.franka.sheet import sheet_files, write_sheet

    return ((layout_files, write_layout, ""), (sheet_files, write_sheet, ""),
            (mesh_files, write_meshes, "meshes"), (moveit_files, write_moveit, "moveit"))


def export_paths(doc: LayoutDoc, out: Path) -> set[Path]:
    """Every file an export of `doc` into `out` writes (what a later export replaces)."""
    return {p for files, _, sub in _parts() for p in files(doc, out / sub)}


def _previous_export(out: Path) -> set[Path]:
    """The files of the export whose layout.json is in `out` (none when there is none, or it is unreadable:
    then nothing is removed)."""
    if not (out / "layout.json").is_file():
        return set()
    try:
        return export_paths(load_layout_file(out / "layout.json"), out)
    except (LayoutImportError, ValueError):
        return set()


def load_layout_file(path: str | os.PathLike) -> LayoutDoc:
    """Read a (possibly hand-edited) layout.json; raises LayoutImportError with one readable line."""
    p = os.fspath(path)
    try:
        return read_layout(p)
    except json.JSONDecodeError as e:
        raise LayoutImportError(ERR_LAYOUT_JSON.format(path=p, line=e.lineno, msg=e.msg)) from None
    except pydantic.ValidationError as e:
        err = e.errors(include_url=False)[0]
        where = "".join(f"[{x}]" if isinstance(x, int) else f".{x}" for x in err["loc"]).lstrip(".") or "<root>"
        more = f" (and {e.error_count() - 1} more)" if e.error_count() > 1 else ""
        raise LayoutImportError(ERR_LAYOUT_FIELD.format(path=p, where=where, msg=err["msg"] + more)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise LayoutImportError(ERR_LAYOUT_READ.format(path=p, msg=getattr(e, "strerror", None) or e)) from None


def default_import_path(layout_path: str | os.PathLike, doc: LayoutDoc) -> Path:
    return Path(layout_path).with_name(f"{doc.source.curriculum_name}_as_built.yaml")


def import_franka(layout_path: str | os.PathLike, out: str | os.PathLike | None = None,
                  tolerance_m: float = DEFAULT_TOLERANCE_M) -> tuple[Path, list[str]]:
    """layout.json -> one-stage curriculum YAML (atomically written); returns its path and the
    warnings. tolerance_m: the measurement tolerance (see coher_kit.franka.importer), metres."""
    doc = load_layout_file(layout_path)
    try:
        _, data, warnings = import_layout(doc, tolerance_m)
    except LayoutImportError as e:
        raise LayoutImportError(f"{os.fspath(layout_path)}: {e}") from None
    target = Path(out) if out is not None else default_import_path(layout_path, doc)
    write_atomic(target, curriculum_yaml(data, doc, sha256_of(layout_path)))
    return target, warnings
