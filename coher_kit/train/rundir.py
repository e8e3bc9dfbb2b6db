"""The run directory: what a run is, what it measured, and checkpoints to resume from.

Layout (all paths relative to the run directory):
  run.json                 identity (task, its sha256, method, seed) and the recipe it started from
  config.yaml              the resolved TrainConfig (what a resume uses)
  runtime.json             the runtime profile, how it was chosen, its values and which change the numbers
  curriculum.yaml          the curriculum file as given (when the task came from one)
  curriculum.resolved.json the curriculum with defaults filled in and complete obstacle lists
  stages.json              the resolved stages (name, delta)
  versions.json            library versions and the git revision of coher-kit
  machine.json             the host: CPU model, logical CPUs, matmul instruction sets (speeds differ),
                           the learner's device (cpu, or cuda with the GPU's name)
  metrics.csv, tb/         one row / TensorBoard point per evaluation
  events.jsonl             stage transitions (episode count at each shift); each resume, with the
                           settings it changed, the library versions, git revision and host it ran with
  checkpoints/ckpt_<episodes>/{state.pt, replay.npz, manifest.json}, checkpoints/latest
  policy_best.pt, policy_final.pt, summary.json
Every file is written atomically (temporary file + os.replace), so a kill never leaves a torn file,
except metrics.csv and events.jsonl: they grow a line at a time, and a kill in mid-append can leave
a last line without its newline, which the readers here drop (a resume then rewrites both files).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import platform
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coher_kit._fs import write_atomic
from coher_kit._lock import LOCK_NAME, DirLock, LockHeld

FORMAT = 1
METRIC_FIELDS = ("episodes", "env_steps", "stage", "stage_name", "success", "critic_loss", "actor_loss",
                 "q_mean", "goal_moved_share", "goal_shift", "updates", "wall_s", "episodes_per_s",
                 "test_played", "success_lo", "success_hi", "difficulty", "bc_loss", "q_filter_pass")
# TensorBoard groups: the deterministic test rollouts' success rate (the one COHER promotes on),
# its interval and the rollouts played are test statistics; everything else is the training's.
TEST_METRICS = ("success", "test_played", "success_lo", "success_hi")


def tensorboard_tag(key: str) -> str:
    """The TensorBoard tag of a metrics.csv column: test/success, train/critic_loss, ..."""
    return f"{'test' if key in TEST_METRICS else 'train'}/{key}"


class RunDirError(RuntimeError):
    """A run directory that cannot be used: holds another run, nothing to resume, corrupt checkpoint."""


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def session_configs(stored: dict, events: list[dict]) -> list[dict]:
    """A run's config in each of its sessions: config.yaml (as started), then that with the
    changes of every resume so far."""
    out = [dict(stored)]
    for ev in events:
        if ev.get("event") == "resumed":
            out.append({**out[-1], **{k: new for k, (_old, new) in ev.get("changed", {}).items()}})
    return out


def effective_config(stored: dict, events: list[dict]) -> dict:
    """A run's config as it is now: config.yaml (as started) with the changes of every resume."""
    return session_configs(stored, events)[-1]


def _whole_lines(path: Path) -> str:
    """The text of an appended file without a torn last line (one a kill in mid-append left
    without its newline)."""
    text = path.read_text()
    return text if not text or text.endswith("\n") else text[: text.rfind("\n") + 1]


def task_sha256(text: str) -> str:
    """The identity of a task file's text, as run.json records it."""
    return sha256_bytes(text.encode())


def library_versions() -> dict[str, str | bool | None]:
    """Versions of the libraries that change results, and the git revision of this checkout."""
    from importlib import metadata

    out: dict[str, str | bool | None] = {"python": sys.version.split()[0]}
    for name in ("coher-kit", "numpy", "torch", "mujoco", "gymnasium", "gymnasium-robotics", "dm-control"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."],
                               cwd=here.parent, capture_output=True, text=True, timeout=20)
        out["git_revision"] = rev.stdout.strip() or None
        out["git_dirty"] = bool(dirty.stdout.strip()) if rev.returncode == 0 and dirty.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        out["git_revision"] = None
    return out


# the CPU features that change how fast a run goes: the matmul paths oneDNN/MKL can take
# (avx512_bf16 / amx_*: the bf16 path of `precision: bf16`; without them the products stay fp32)
SPEED_FLAGS = ("avx2", "avx512f", "avx512_vnni", "avx512_bf16", "amx_tile", "amx_bf16")


def cpu_facts(cpuinfo: str) -> dict:
    """Model name and the SPEED_FLAGS present, from the text of /proc/cpuinfo (first processor)."""
    model, flags = None, set()
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and model is None:
            model = value.strip()
        elif key == "flags" and not flags:
            flags = set(value.split())
    return {"cpu_model": model, "cpu_flags": [f for f in SPEED_FLAGS if f in flags]}


def machine_info(device=None) -> dict:
    """The host a run or benchmark ran on. Episodes/s and throughput depend on it: two machines
    of the same 2-core kind differed 2.4-4.5x in bare MuJoCo steps/s (docs/results.md), so a rate
    is only comparable with one measured on the same host. device: the learner's torch device,
    recorded as `learner_device` (with the GPU's name on CUDA): `device: auto` in config.yaml
    does not say which one a session used, and CPU and GPU products differ in their last bits."""
    try:
        facts = cpu_facts(Path("/proc/cpuinfo").read_text())
    except OSError:  # not Linux
        facts = {"cpu_model": platform.processor() or None, "cpu_flags": None}
    try:
        import torch

        capability = torch.backends.cpu.get_cpu_capability()
    except (ImportError, AttributeError):
        capability = None
    out = {**facts, "logical_cpus": os.cpu_count(), "torch_cpu_capability": capability,
           "machine": platform.machine(), "system": platform.system()}
    if device is not None:
        out["learner_device"] = str(device)
        if getattr(device, "type", None) == "cuda":
            import torch

            out["gpu"] = torch.cuda.get_device_name(device)
    return out


@dataclass(frozen=True)
class RunIdentity:
    task: str
    task_sha256: str
    method: str
    seed: int

    def describe(self) -> str:
        return f"task '{self.task}', method {self.method}, seed {self.seed}"


class ChecksumError(ValueError):
    """A checkpoint file that does not match its manifest; `name` is the file's."""

    def __init__(self, name: str):
        super().__init__(f"{name} does not match its checksum")
        self.name = name


def read_checkpoint_files(ckpt: Path, names: tuple[str, ...] | None = None) -> dict[str, bytes]:
    """The files of a checkpoint directory (all its manifest lists, or `names`), each checked
    against the manifest's sha256: ChecksumError on a mismatch; OSError, ValueError or KeyError for
    a missing or unreadable manifest or file."""
    digests = json.loads((ckpt / "manifest.json").read_text())["sha256"]
    blobs = {k: (ckpt / k).read_bytes() for k in (digests if names is None else names)}
    for k, data in blobs.items():
        if sha256_bytes(data) != digests[k]:
            raise ChecksumError(k)
    return blobs


def latest_checkpoint_in(ckpt_root: Path) -> Path | None:
    """The checkpoint `latest` names in a run's checkpoints/ folder; where that directory is gone,
    the copy a same-count save moved aside, else the newest one left (after a corrupt one was
    deleted, as advised). None without a `latest` pointer."""
    pointer = ckpt_root / "latest"
    if not pointer.exists():
        return None
    name = pointer.read_text().strip()
    if (ckpt_root / name).is_dir():
        return ckpt_root / name
    if (ckpt_root / f".{name}.old").is_dir():
        return ckpt_root / f".{name}.old"
    left = sorted(p for p in ckpt_root.glob("ckpt_*") if p.is_dir())
    return left[-1] if left else None


class RunDir:
    """A run directory opened for a new run (`create`) or for resuming (`open_for_resume`)."""

    def __init__(self, root: Path, identity: RunIdentity):
        self.root = Path(root)
        self.identity = identity
        self.ckpt_root = self.root / "checkpoints"
        self._tb = None
        self.lock = DirLock(self.root, "run directory")
        self.lock_note: str | None = None  # set when a stale lock of a crashed process was taken over

    # --- opening ------------------------------------------------------------------------------

    @staticmethod
    def _read_identity(root: Path) -> RunIdentity | None:
        meta = root / "run.json"
        if not meta.exists():
            return None
        try:
            d = json.loads(meta.read_text())
            return RunIdentity(d["task"], d["task_sha256"], d["method"], int(d["seed"]))
        except (ValueError, KeyError, TypeError) as e:
            raise RunDirError(f"{meta}: unreadable run description ({e})") from None

    @staticmethod
    def recipe_of(root: Path) -> str | None:
        """The recipe a run started from, from its run.json (None: none recorded, a run started
        before recipes, or no run.json)."""
        try:
            return json.loads((Path(root) / "run.json").read_text()).get("recipe")
        except (OSError, ValueError, AttributeError):
            return None

    @classmethod
    def open(cls, root: Path, identity: RunIdentity, resume: bool, meta: dict | None = None) -> RunDir:
        """Check that `root` may hold this run (a new run writes run.json: the identity and `meta`)
        and take its lock (one writer at a time; `close()` frees it). Raises RunDirError with the
        reason, also while another process writes it."""
        root = Path(root)
        if resume and not root.is_dir():
            raise RunDirError(f"{root}: no run to resume here (no run.json); drop --resume to start one")
        lock = DirLock(root, "run directory")
        try:
            note = lock.acquire()  # before reading anything: the holder may be writing it right now
        except LockHeld as e:
            raise RunDirError(str(e)) from None
        try:
            run = cls._open_locked(root, identity, resume, meta)
        except BaseException:
            lock.release()
            raise
        run.lock, run.lock_note = lock, note
        return run

    @classmethod
    def check(cls, root: Path, identity: RunIdentity, resume: bool) -> None:
        """The checks of `open` without its lock or its writes: RunDirError where `root` cannot hold
        this run, or another process writes it now. Cheap, for a caller with slow work (recording
        demonstrations) to do before `open`, which checks again under the lock."""
        root = Path(root)
        try:
            DirLock(root, "run directory").check()
        except LockHeld as e:
            raise RunDirError(str(e)) from None
        cls._check_identity(root, identity, resume)

    @classmethod
    def _check_identity(cls, root: Path, identity: RunIdentity, resume: bool) -> None:
        existing = cls._read_identity(root) if root.exists() else None
        if resume:
            if existing is None:
                raise RunDirError(f"{root}: no run to resume here (no run.json); drop --resume to start one")
            if existing != identity:
                if existing.describe() == identity.describe():
                    raise RunDirError(f"{root}: the curriculum file differs from the one this run was started "
                                      f"with ({root / 'curriculum.yaml'}); resume with that file")
                raise RunDirError(f"{root}: holds another run ({existing.describe()}), not {identity.describe()}")
            return
        if existing is not None:
            raise RunDirError(f"{root}: already holds a run ({existing.describe()}); "
                              "pass --resume to continue it or choose another --run-dir")
        if root.exists() and any(p.name != LOCK_NAME for p in root.iterdir()):
            raise RunDirError(f"{root}: directory is not empty and holds no coher-kit run; choose another --run-dir")

    @classmethod
    def _open_locked(cls, root: Path, identity: RunIdentity, resume: bool, meta: dict | None) -> RunDir:
        cls._check_identity(root, identity, resume)
        if resume:
            return cls(root, identity)
        root.mkdir(parents=True, exist_ok=True)
        run = cls(root, identity)
        write_atomic(root / "run.json", json.dumps({"format": FORMAT, **identity.__dict__, **(meta or {})}, indent=2) + "\n")
        return run

    def write_setup(self, config_yaml: str, stages: list[dict], curriculum_text: str | None = None,
                    curriculum_resolved: dict | None = None, device=None, runtime: dict | None = None) -> None:
        write_atomic(self.root / "config.yaml", config_yaml)
        if runtime is not None:
            write_atomic(self.root / "runtime.json", json.dumps(runtime, indent=2) + "\n")
        write_atomic(self.root / "stages.json", json.dumps(stages, indent=2) + "\n")
        if curriculum_text is not None:
            write_atomic(self.root / "curriculum.yaml", curriculum_text)
        if curriculum_resolved is not None:
            write_atomic(self.root / "curriculum.resolved.json", json.dumps(curriculum_resolved, indent=2) + "\n")
        write_atomic(self.root / "versions.json", json.dumps(library_versions(), indent=2) + "\n")
        write_atomic(self.root / "machine.json", json.dumps(machine_info(device), indent=2) + "\n")
        (self.root / "events.jsonl").touch()  # from the start, empty until the first shift or resume

    # --- metrics and events ---------------------------------------------------------------------

    def tensorboard(self, purge_step: int | None = None):
        if self._tb is None:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:  # tensorboard missing: the CSV still has everything
                return None
            self._tb = SummaryWriter(str(self.root / "tb"), purge_step=purge_step)
        return self._tb

    def append_metrics(self, row: dict) -> None:
        path = self.root / "metrics.csv"
        # a run started by an older version keeps its file's columns: only the header is read (a
        # header without its newline, torn by a kill, counts as no header, as _whole_lines does)
        header = ""
        if path.exists():
            with open(path, newline="") as f:
                header = f.readline()
        new = not header.endswith("\n")
        fields = METRIC_FIELDS if new else tuple(header.rstrip("\r\n").split(","))
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields)
            if new:
                w.writeheader()
            w.writerow({k: row.get(k, "") for k in fields})
        tb = self.tensorboard()
        if tb is not None:
            for k, v in row.items():
                if isinstance(v, (int, float)) and k != "episodes":
                    tb.add_scalar(tensorboard_tag(k), v, global_step=int(row["episodes"]))
            tb.flush()

    def append_event(self, event: dict) -> None:
        with open(self.root / "events.jsonl", "a") as f:
            f.write(json.dumps(event) + "\n")

    def read_metrics(self) -> list[dict]:
        return self.metrics_of(self.root)

    @staticmethod
    def metrics_of(root: Path) -> list[dict]:
        """The rows of `root`/metrics.csv (none when it is missing), a torn last row dropped (the
        trainer's resume and the report read metrics through here)."""
        path = Path(root) / "metrics.csv"
        if not path.is_file():
            return []
        return list(csv.DictReader(io.StringIO(_whole_lines(path), newline="")))

    def read_events(self) -> list[dict]:
        return self.events_of(self.root)

    @staticmethod
    def events_of(root: Path) -> list[dict]:
        """The events of the run directory `root` (none when it has no events.jsonl). A line that
        is not JSON raises RunDirError naming the file and the line (the trainer's resume and
        the report read events through here)."""
        path = Path(root) / "events.jsonl"
        if not path.is_file():
            return []
        out = []
        for n, line in enumerate(_whole_lines(path).splitlines(), 1):
            if line.strip():
                try:
                    event = json.loads(line)
                except json.JSONDecodeError:
                    raise RunDirError(f"{path}:{n}: not a JSON line") from None
                if not isinstance(event, dict):
                    raise RunDirError(f"{path}:{n}: not a JSON object")
                out.append(event)
        return out

    def truncate_after(self, episodes: int) -> None:
        """Drop metric rows and events newer than a checkpoint (they are redone after resume), and
        the `resumed` events of earlier sessions that started from this same checkpoint: nothing
        they did is kept (they saved no later checkpoint), so neither their setting changes nor
        their machine belong to the run's record."""
        # both files are read (and a damaged one refused) before either is rewritten
        rows = [r for r in self.read_metrics() if int(r["episodes"]) <= episodes]
        events = [e for e in self.read_events() if int(e["episodes"]) < episodes
                  or (int(e["episodes"]) == episodes and e.get("event") != "resumed")]
        if (self.root / "metrics.csv").exists():
            buf = io.StringIO()
            w = csv.DictWriter(buf, fieldnames=METRIC_FIELDS, lineterminator="\r\n")
            w.writeheader()
            w.writerows(rows)
            write_atomic(self.root / "metrics.csv", buf.getvalue())
        if (self.root / "events.jsonl").exists():
            write_atomic(self.root / "events.jsonl", "".join(json.dumps(e) + "\n" for e in events))

    # --- checkpoints ----------------------------------------------------------------------------

    def save_checkpoint(self, episodes: int, state: dict, replay: dict[str, np.ndarray], keep: int,
                        protect: frozenset[int] = frozenset()) -> Path:
        """Write checkpoints/ckpt_<episodes>/ atomically (a directory rename) and point `latest` at it.
        The `keep` newest are kept, and those of the episode counts in `protect` (never deleted)."""
        import torch

        self.ckpt_root.mkdir(exist_ok=True)
        name = f"ckpt_{episodes:09d}"
        final = self.ckpt_root / name
        tmp = self.ckpt_root / f".{name}.tmp"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        files = {}
        buf = io.BytesIO()
        torch.save(state, buf)
        files["state.pt"] = buf.getvalue()
        buf = io.BytesIO()
        np.savez(buf, **replay)
        files["replay.npz"] = buf.getvalue()
        for fname, data in files.items():
            write_atomic(tmp / fname, data)
        manifest = {"format": FORMAT, "episodes": episodes, "sha256": {k: sha256_bytes(v) for k, v in files.items()}}
        write_atomic(tmp / "manifest.json", json.dumps(manifest, indent=2) + "\n")
        # a checkpoint of the same episode count (the last one of a run, or one right after Ctrl-C)
        # is moved aside, not deleted, until the new one is in place: latest_checkpoint() finds it
        # should the process die between the two renames
        aside = self.ckpt_root / f".{name}.old"
        if aside.exists():
            shutil.rmtree(aside)
        if final.exists():
            os.replace(final, aside)
        os.replace(tmp, final)
        write_atomic(self.ckpt_root / "latest", name + "\n")
        if aside.exists():
            shutil.rmtree(aside)
        kept = {f"ckpt_{e:09d}" for e in protect}
        for old in sorted(p for p in self.ckpt_root.glob("ckpt_*") if p.is_dir())[:-keep]:
            if old.name not in kept:
                shutil.rmtree(old)
        return final

    def latest_checkpoint(self) -> Path | None:
        """The checkpoint `latest` names (see `latest_checkpoint_in`)."""
        return latest_checkpoint_in(self.ckpt_root)

    def load_checkpoint(self, path: Path | None = None) -> tuple[dict, dict[str, np.ndarray], Path]:
        """Read and verify a checkpoint (the latest by default). Raises RunDirError when corrupt."""
        import torch

        path = path or self.latest_checkpoint()
        if path is None:
            raise RunDirError(f"{self.root}: no checkpoint to resume from")
        others = sorted(p.name for p in self.ckpt_root.glob("ckpt_*") if p.is_dir() and p != path)
        hint = f"; delete it to resume from {others[-1]}" if others else ""
        try:
            blobs = read_checkpoint_files(path)
            state = torch.load(io.BytesIO(blobs["state.pt"]), map_location="cpu", weights_only=False)
            with np.load(io.BytesIO(blobs["replay.npz"])) as z:
                replay = {k: z[k] for k in z.files}
        except (OSError, ValueError, KeyError, EOFError, RuntimeError) as e:
            raise RunDirError(f"{path}: corrupt checkpoint ({e}){hint}") from None
        return state, replay, path

    # --- results --------------------------------------------------------------------------------

    def save_policy(self, name: str, policy: dict) -> Path:
        import torch

        buf = io.BytesIO()
        torch.save(policy, buf)
        path = self.root / name
        write_atomic(path, buf.getvalue())
        return path

    def write_summary(self, summary: dict) -> None:
        write_atomic(self.root / "summary.json", json.dumps(summary, indent=2) + "\n")

    def write_timing(self, timing: dict) -> None:
        """timing.json: where the wall time went, per stage and part (coher_kit/train/timing.py)."""
        write_atomic(self.root / "timing.json", json.dumps(timing, indent=2) + "\n")

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
            self._tb = None
        self.lock.release()
