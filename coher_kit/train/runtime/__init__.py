"""Runtime profiles: how one training run spreads over the machine, apart from what it computes.

The runtime fields of TrainConfig (RUNTIME_FIELDS, the section "runtime") decide where episodes are
played, how many env copies step together and how many threads the learner uses. A profile sets
them for one kind of placement; `choose_profile` picks one from the cores a run has to itself
(the cores available, divided by the runs of a sweep that play side by side). A `--config` file
still overrides any of them. Some of them change a run's numbers (NUMBER_FIELDS: another order of
episodes and updates, other test tasks, other last bits of the products); the run directory's
runtime.json records the profile, its values and which of them those are.

The kernels and fused optimiser steps behind these fields are in `kernels.py` (it imports torch;
this module does not, so `coher-kit config show` and `recipes` start fast).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

RUNTIME_FIELDS = ("num_envs", "collector", "overlap_updates", "parallel_grads", "grads_yield", "torch_threads",
                  "test_envs", "cpu_linear", "precision")
# runtime fields that change a run's numbers; the others are tested to give the same numbers on a
# CPU learner (torch_threads is not: products split over other thread counts may round otherwise)
NUMBER_FIELDS = ("num_envs", "overlap_updates", "test_envs", "cpu_linear", "precision")


@dataclass(frozen=True)
class RuntimeProfile:
    """A named set of runtime-field values (the fields it leaves out keep TrainConfig's defaults)."""

    name: str
    summary: str
    values: dict = field(default_factory=dict)


PROFILES = {p.name: p for p in (
    RuntimeProfile("standard", "a run with two or more cores: TrainConfig's runtime defaults (2 env worker "
                   "processes, gradients on two threads, torch on half the cores), the linear kernels probed",
                   {"cpu_linear": "auto"}),
    RuntimeProfile("one-core", "one run per core (a sweep with --workers = cores): 1 env copy, 1 torch thread, "
                   "gradients on one thread, the test rollouts on 10 copies in the run's process, the linear "
                   "kernels probed", {"num_envs": 1, "torch_threads": 1, "parallel_grads": False, "test_envs": 10,
                                      "cpu_linear": "auto"}),
)}
AUTO = "auto"
UNKNOWN_PROFILE = "--runtime: unknown runtime profile '{name}' (choose {known})"


def cores_available() -> int:
    """The CPU cores this process may run on (its affinity where the OS says, else all of them)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def choose_profile(cores: int | None = None, runs: int = 1) -> str:
    """The profile for one of `runs` runs side by side on `cores` cores (default: those available):
    one-core where a run has a single core to itself, else standard."""
    cores = cores_available() if cores is None else cores
    return "one-core" if cores // max(1, runs) <= 1 else "standard"


def profile_names() -> tuple[str, ...]:
    return (AUTO, *PROFILES)


def resolve_profile(name: str | None, runs: int = 1) -> tuple[str, str]:
    """(profile name, how it was chosen) for --runtime NAME; None or 'auto' choose from the cores.
    Raises ValueError for an unknown name."""
    if name in (None, AUTO):
        cores = cores_available()
        chosen = choose_profile(cores, runs)
        return chosen, f"automatically: {cores} cores, {runs} run{'s' if runs > 1 else ''} side by side"
    if name not in PROFILES:
        raise ValueError(UNKNOWN_PROFILE.format(name=name, known=", ".join(profile_names())))
    return name, "--runtime"


def runtime_record(profile: str, chosen: str, config: dict, kernel_probe: dict | None = None) -> dict:
    """What runtime.json holds: the profile, how it was chosen, the run's runtime values (after any
    --config override), which of them change the numbers, and the kernel probe that resolved
    `cpu_linear: auto` (timings of both kernels, the choice)."""
    out = {"profile": profile, "chosen": chosen, "cores_available": cores_available(),
           "values": {k: config[k] for k in RUNTIME_FIELDS}, "changes_numbers": list(NUMBER_FIELDS)}
    if kernel_probe is not None:
        out["kernel_probe"] = kernel_probe
    return out
