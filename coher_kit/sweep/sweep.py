"""`coher-kit sweep`: every (method, seed) as an ordinary run directory, locally or on Ray.

Layout: OUT/<method>/seed_<s>/ (a `coher-kit train` run directory), OUT/logs/<method>_seed_<s>.log.
Each run is a separate `coher-kit train` process, so a sweep is exactly the runs a person would
start by hand. Restarting a sweep skips finished runs (summary.json written) and resumes the
others from their last checkpoint.
"""

from __future__ import annotations

import dataclasses
import io
import os
import re
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
from pathlib import Path

from coher_kit._lock import LOCK_NAME, DirLock, LockHeld
from coher_kit.train.envs import STOP_SIGNALS
from coher_kit.train.runtime import choose_profile


class SweepError(ValueError):
    """Bad sweep arguments; the message names the argument."""


def parse_seeds(text: str) -> list[int]:
    """'0-4,9' -> [0, 1, 2, 3, 4, 9]."""
    seeds: list[int] = []
    for part in text.split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise SweepError(f"--seeds: '{part}' is not a seed or a range like 0-19")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise SweepError(f"--seeds: range '{part}' runs backwards")
        seeds.extend(range(lo, hi + 1))
    return sorted(set(seeds))


@dataclasses.dataclass(frozen=True)
class RunSpec:
    method: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.method}_seed_{self.seed}"

    def run_dir(self, out: Path) -> Path:
        return out / self.method / f"seed_{self.seed}"


def run_state(run_dir: Path, max_episodes: int | None = None) -> str:
    """'done' (summary written), 'resume' (a checkpoint to continue from) or 'new'.

    A run that stopped at a smaller budget than max_episodes resumes (the budget grew)."""
    summary = run_dir / "summary.json"
    if summary.is_file():
        import json

        try:
            s = json.loads(summary.read_text())
            grown = s.get("result") == "budget" and max_episodes is not None and int(s["episodes"]) < max_episodes
        except (OSError, ValueError, KeyError, TypeError):
            grown = False
        return "resume" if grown else "done"
    if (run_dir / "run.json").is_file() and (run_dir / "checkpoints" / "latest").is_file():
        return "resume"
    return "new"


def train_command(curriculum: Path, spec: RunSpec, run_dir: Path, resume: bool, extra: list[str],
                  runtime: str | None = None) -> list[str]:
    """The `coher-kit train` command of one run. runtime: the runtime profile of a new run; a
    resumed run keeps the settings recorded in its run directory, so it gets none."""
    cmd = [sys.executable, "-m", "coher_kit.cli", "train", str(curriculum), "--method", spec.method,
           "--seed", str(spec.seed), "--run-dir", str(run_dir), "--no-progress", *extra]
    if runtime is not None and not resume:
        cmd += ["--runtime", runtime]
    return cmd + (["--resume"] if resume else [])


def _option(extra: list[str], name: str) -> str | None:
    """The value of `--name V` or `--name=V` among the `train` arguments."""
    for i, arg in enumerate(extra):
        if arg == name or arg.startswith(name + "="):
            return arg.partition("=")[2] if "=" in arg else (extra[i + 1] if i + 1 < len(extra) else "")
    return None


def _budget(extra: list[str]) -> int | None:
    """The per-run episode budget the `train` arguments give: `--max-episodes N` (or `=N`), else
    `max_episodes` of the `--config` file, as `coher-kit train` reads them."""
    value, config = _option(extra, "--max-episodes"), _option(extra, "--config")
    if value is None and config:
        from coher_kit.train.config import ConfigError, load_overrides

        try:
            value = load_overrides(Path(config)).get("max_episodes")
        except ConfigError as e:
            raise SweepError(str(e)) from None
    if value is None:
        return None
    try:
        return int(value)
    except (TypeError, ValueError):
        raise SweepError(f"--max-episodes: expected a whole number of episodes, got '{value}'") from None


def _prepare(run_dir: Path, extra: list[str]) -> bool:
    """Make run_dir ready; returns True when the run resumes. A run killed before its first
    checkpoint holds nothing worth keeping and starts again."""
    state = run_state(run_dir, _budget(extra))
    if state == "new" and run_dir.exists():
        shutil.rmtree(run_dir)
    return state == "resume"


@dataclasses.dataclass
class Progress:
    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    running: int = 0
    started: float = dataclasses.field(default_factory=time.monotonic)

    def line(self) -> str:
        finished = self.done + self.failed
        el = time.monotonic() - self.started
        todo = self.total - self.skipped - finished
        eta = f"{el / finished * todo / 60:.1f} min" if finished and todo else "-"
        return (f"sweep: {self.done + self.skipped}/{self.total} done ({self.skipped} from before), "
                f"{self.running} running, {self.failed} failed, ETA {eta}")


def _local_run(curriculum: Path, spec: RunSpec, out: Path, extra: list[str], procs: dict, lock, stop,
               runtime: str | None = None) -> int:
    run_dir = spec.run_dir(out)
    resume = _prepare(run_dir, extra)
    log = out / "logs" / f"{spec.name}.log"
    with open(log, "ab") as f:
        p = subprocess.Popen(train_command(curriculum, spec, run_dir, resume, extra, runtime), stdout=f, stderr=subprocess.STDOUT,
                             start_new_session=True)  # our Ctrl-C handler forwards SIGINT itself
        with lock:
            procs[spec] = p
            if stop.is_set():  # Ctrl-C came while this run was starting
                p.send_signal(signal.SIGINT)
        rc = p.wait()
    with lock:
        procs.pop(spec, None)
    return rc


def _tar_dir(path: Path) -> bytes | None:
    if not path.exists():
        return None
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:  # the lock belongs to this machine's writers
        tar.add(path, arcname="run", filter=lambda info: None if Path(info.name).name == LOCK_NAME else info)
    return buf.getvalue()


def _untar_into(blob: bytes, dest: Path) -> None:
    """Replace dest by the tarred run, never leaving a half-extracted directory in its place."""
    # one fresh scratch directory holds the new copy and, for a moment, the old one: a gather
    # stopped half-way leaves only dot-directories, which find_runs does not read
    tmp = Path(tempfile.mkdtemp(prefix=".gather-", dir=dest.parent))
    with tarfile.open(fileobj=io.BytesIO(blob), mode="r:gz") as tar:
        tar.extractall(tmp, filter="data")
    if dest.exists():
        os.replace(dest, tmp / "old")
    os.replace(tmp / "run", dest)
    shutil.rmtree(tmp, ignore_errors=True)


def ray_train(curriculum_name: str, curriculum_text: str, spec: RunSpec, run_blob: bytes | None,
              extra: list[str], hide_gpus: bool = False, runtime: str | None = None) -> tuple[int, bytes | None, str]:
    """Body of one Ray task: train in a scratch directory on whichever node runs it and send the
    run directory back as a tarball (no shared file system needed). hide_gpus: the training
    process sees no GPU (CUDA_VISIBLE_DEVICES=''), which Ray itself no longer sets for a task that
    reserved none."""
    with tempfile.TemporaryDirectory(prefix="coher-sweep-") as scratch:
        scratch = Path(scratch)
        cur = scratch / curriculum_name
        cur.write_text(curriculum_text)
        run_dir = scratch / "run"
        if run_blob is not None:
            with tarfile.open(fileobj=io.BytesIO(run_blob), mode="r:gz") as tar:
                tar.extractall(scratch, filter="data")
        resume = _prepare(run_dir, extra)
        env = {**os.environ, "CUDA_VISIBLE_DEVICES": ""} if hide_gpus else None
        p = subprocess.run(train_command(cur, spec, run_dir, resume, extra, runtime), capture_output=True, text=True,
                           env=env)
        return p.returncode, _tar_dir(run_dir), p.stdout + p.stderr


def _check_same_curriculum(curriculum: Path, run_dirs: list[Path]) -> None:
    """SweepError when a run already in the sweep directory was trained on another version of the
    curriculum file: it would be skipped as done (or refused on resume) and reported as a result
    of this one."""
    import json

    from coher_kit.train.rundir import task_sha256

    want = task_sha256(curriculum.read_text())
    for d in run_dirs:
        try:
            have = json.loads((d / "run.json").read_text()).get("task_sha256")
        except (OSError, ValueError, AttributeError):
            continue  # no run yet, or not readable: _prepare and the train command decide
        if have is not None and have != want:
            raise SweepError(f"{d}: trained on another version of {curriculum.name} (the file changed since); "
                             "sweep into another --out, or restore the file")


def _check_sweep_dir(out: Path) -> None:
    """--out is new, empty, or a sweep's (as `train --run-dir` refuses a folder of something else)."""
    from coher_kit.train.config import METHODS

    if not out.is_dir():
        return
    if (out / "run.json").exists():
        raise SweepError(f"--out {out}: holds a single training run (run.json), not a sweep; choose another --out")
    entries = [p for p in out.iterdir() if not p.name.startswith(".")]
    if entries and not any(p.is_dir() and p.name in ("logs", "report", *METHODS) for p in entries):
        raise SweepError(f"--out {out}: directory is not empty and holds no coher-kit sweep; choose another --out")


def _check_gpus(gpus: float) -> None:
    """What Ray accepts as a task's GPUs: 0, a fraction from 0.0001 to 1, or a whole number."""
    import math

    if not math.isfinite(gpus) or gpus < 0:
        raise SweepError(f"--gpus-per-run: must be a finite number of 0 or more, got {gpus:g}")
    if 0 < gpus < 1e-4 or (gpus > 1 and not float(gpus).is_integer()):
        raise SweepError(f"--gpus-per-run: Ray reserves fractions from 0.0001 to 1 or whole GPUs, got {gpus:g}")


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A 'host:port' (or ray://host:port) Ray address must accept a connection: ray.init retries an
    unreachable one for minutes, printing its own log lines. 'auto' is resolved as Ray would and
    the address found is probed the same way (a stale session file names a dead cluster)."""
    # 'auto': where Ray's own lookup would connect (RAY_ADDRESS, a running GCS, or the last cluster's
    # file, which outlives a cluster that died); nothing found: ray.init refuses 'auto' at once
    target = _resolve_auto() if address == "auto" else address
    if target is not None:
        _probe(address, target, timeout_s)


def _resolve_auto() -> str | None:
    try:
        from ray._private.services import get_ray_address_from_environment
    except ImportError:  # Ray not installed (refused later) or its internals moved: ray.init decides
        return None
    try:
        found = get_ray_address_from_environment("auto", None)
    except Exception:  # noqa: BLE001 - Ray's lookup failing means no cluster; ray.init words it
        return None
    return None if found in (None, "auto", "local") else found


def _probe(address: str, target: str, timeout_s: float) -> None:
    import socket

    host, sep, port = target.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit() or not host or (":" in host and not host.startswith("[")):
        return  # 'auto', no port, or an unbracketed IPv6 address: Ray's own lookup
    where = "there" if target == address else f"at {target}, the address Ray found for it"
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise SweepError(f"--ray-address {address}: no Ray cluster answers {where} ({e.strerror or e})") from None
    if not target.startswith("ray://") and not _speaks_grpc(f"{host}:{port}", timeout_s):
        # Ray's GCS is a gRPC server; ray.init waits minutes on one that is not (an HTTP server, say)
        raise SweepError(f"--ray-address {address}: no Ray cluster answers {where} (the server there does not "
                         "speak gRPC)")


def _speaks_grpc(target: str, timeout_s: float) -> bool:
    try:
        import grpc  # installed with Ray
    except ImportError:
        return True  # cannot tell: ray.init decides
    channel = grpc.insecure_channel(target)
    try:
        grpc.channel_ready_future(channel).result(timeout=timeout_s)
        return True
    except grpc.FutureTimeoutError:
        return False
    finally:
        channel.close()


def run_sweep(curriculum: Path, methods: list[str], seeds: list[int], out: Path, workers: int | None = None,
              ray_address: str | None = None, extra: list[str] | None = None, echo=print,
              gpus_per_run: float = 0.0, runtime: str | None = None) -> dict:
    """Run (or continue) every (method, seed). Returns {'done': [...], 'failed': [...], 'skipped': [...]}.

    runtime: the runtime profile of the new runs; None = chosen from the cores per run (`workers`
    runs side by side; a Ray task reserves one CPU, so one-core). Resumed runs keep theirs.

    gpus_per_run: the GPUs Ray reserves for each run (fractions share one). With 0 the runs see no
    GPU (CUDA_VISIBLE_DEVICES=''), so `device: auto` trains on the CPU there. Local sweeps do not
    split GPUs: their runs all see every GPU, and `auto` puts each on the first."""
    _check_gpus(gpus_per_run)
    if gpus_per_run and ray_address is None:
        raise SweepError("--gpus-per-run needs --ray-address (local sweeps do not split GPUs)")
    if ray_address is not None:
        _check_reachable(ray_address)  # before anything is written
        _connect_ray(ray_address)  # ... or printed: a refusal is one line
    curriculum, out, extra = Path(curriculum), Path(out), list(extra or [])
    _check_sweep_dir(out)
    lock = DirLock(out, "sweep directory")  # a second copy of this sweep would restart its runs
    try:
        note = lock.acquire()
    except LockHeld as e:
        raise SweepError(str(e)) from None
    try:
        if note:
            echo(f"note: {note}")
        return _run_locked(curriculum, methods, seeds, out, workers, ray_address, extra, echo, gpus_per_run, runtime)
    finally:
        lock.release()


def _run_locked(curriculum: Path, methods, seeds, out: Path, workers, ray_address, extra, echo, gpus_per_run,
                runtime: str | None) -> dict:
    (out / "logs").mkdir(parents=True, exist_ok=True)
    specs = [RunSpec(m, s) for m in methods for s in seeds]
    _check_same_curriculum(curriculum, [s.run_dir(out) for s in specs])
    budget = _budget(extra)
    todo = [s for s in specs if run_state(s.run_dir(out), budget) != "done"]
    prog = Progress(total=len(specs), skipped=len(specs) - len(todo))
    result = {"done": [], "failed": [], "skipped": [s.name for s in specs if s not in todo]}
    echo(prog.line())
    if not todo:
        return result
    if ray_address is not None:
        _sweep_ray(curriculum, todo, out, ray_address, extra, budget, prog, result, echo, gpus_per_run,
                   runtime or "one-core")
    else:
        workers = workers or os.cpu_count() or 1
        _sweep_local(curriculum, todo, out, workers, extra, budget, prog, result, echo,
                     runtime or choose_profile(runs=workers))
    return result


def _finish(spec: RunSpec, rc: int, out: Path, prog: Progress, result: dict, echo, budget: int | None) -> None:
    ok = rc == 0 and run_state(spec.run_dir(out), budget) == "done"
    prog.running -= 1
    if ok:
        prog.done += 1
        result["done"].append(spec.name)
    else:
        prog.failed += 1
        result["failed"].append(spec.name)
        echo(f"sweep: {spec.name} failed (exit {rc}); see {out / 'logs' / (spec.name + '.log')}")
    echo(prog.line())


def _sweep_local(curriculum, todo, out, workers, extra, budget, prog, result, echo, runtime=None) -> None:
    """One `coher-kit train` process per run, `workers` at a time. Ctrl-C or SIGTERM stops starting
    runs and sends SIGINT to the running ones (each saves a checkpoint), then raises KeyboardInterrupt."""
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    procs: dict = {}
    lock = threading.Lock()
    stop = threading.Event()

    def on_stop(signum, frame):  # Ctrl-C, or SIGTERM (a batch scheduler, a service manager)
        stop.set()
        with lock:
            for p in procs.values():
                p.send_signal(signal.SIGINT)

    old = {sig: signal.signal(sig, on_stop) for sig in STOP_SIGNALS}
    pending: dict = {}
    queue = list(todo)
    try:
        with ThreadPoolExecutor(max_workers=workers) as pool:
            while pending or (queue and not stop.is_set()):
                while queue and not stop.is_set() and len(pending) < workers:
                    spec = queue.pop(0)
                    pending[pool.submit(_local_run, curriculum, spec, out, extra, procs, lock, stop, runtime)] = spec
                    prog.running += 1
                finished, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                for fut in finished:
                    spec = pending.pop(fut)
                    if stop.is_set() and run_state(spec.run_dir(out), budget) != "done":
                        prog.running -= 1  # interrupted, resumes next time: not a failure
                        continue
                    _finish(spec, fut.result(), out, prog, result, echo, budget)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    if stop.is_set():
        echo("sweep: interrupted; running runs saved a checkpoint; run the same command again to continue")
        raise KeyboardInterrupt


def _connect_ray(address: str) -> None:
    """Connect to the Ray cluster at address ('local' starts a throw-away one on this machine);
    SweepError with one line when none answers there (no cluster, or a server that is not Ray)."""
    try:
        import ray
    except ImportError:
        raise SweepError("--ray-address needs Ray: pip install 'coher-kit[ray]'") from None
    if ray.is_initialized():
        return
    import logging

    try:
        if address == "local":  # a throw-away single-machine cluster (tests, laptops)
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
        else:
            ray.init(address=address, log_to_driver=False, logging_level=logging.ERROR)
    except (ConnectionError, RuntimeError, ValueError, TimeoutError) as e:
        # ConnectionError: no cluster for 'auto'; ray.exceptions.AuthenticationError (a
        # ConnectionError too): a server that is not Ray's, or a cluster that wants a token
        reason = str(e).strip().split(". ")[0].splitlines()[0] if str(e).strip() else type(e).__name__
        raise SweepError(f"--ray-address {address}: no Ray cluster to connect to ({reason})") from None


def _sweep_ray(curriculum, todo, out, address, extra, budget, prog, result, echo, gpus: float = 0.0,
               runtime: str | None = None) -> None:
    import ray

    _connect_ray(address)
    have = ray.cluster_resources().get("GPU", 0) if gpus else 0
    if gpus and have < gpus:
        echo(f"warning: the Ray cluster has {have:g} GPUs now, each run asks for {gpus:g}: the runs wait until "
             "enough GPUs join")
    task = ray.remote(num_cpus=1, num_gpus=gpus)(ray_train)
    text = curriculum.read_text()
    refs = {}
    for spec in todo:
        blob = _tar_dir(spec.run_dir(out)) if run_state(spec.run_dir(out), budget) == "resume" else None
        refs[task.remote(curriculum.name, text, spec, blob, extra, gpus == 0, runtime)] = spec
        prog.running += 1
    while refs:
        ready, _ = ray.wait(list(refs), num_returns=1)
        spec = refs.pop(ready[0])
        try:
            rc, blob, log = ray.get(ready[0])
        except Exception as e:  # noqa: BLE001 - a lost node or worker: report, keep gathering
            rc, blob, log = 1, None, f"ray task failed: {e}\n"
        (out / "logs" / f"{spec.name}.log").write_text(log)
        if blob is not None:
            spec.run_dir(out).parent.mkdir(parents=True, exist_ok=True)
            _untar_into(blob, spec.run_dir(out))
        _finish(spec, rc, out, prog, result, echo, budget)
