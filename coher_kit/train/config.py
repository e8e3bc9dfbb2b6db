"""Training configuration: one frozen model, defaults from the COHER paper (Table 2) and the authors' code.

Sources: paper Table 2 / Algorithm 1 ("paper"), the authors' published code erdiphd/COHER,
folder code/coher (a fork of the HGG code; "code"). Where the two differ the field says which
one the default follows and how to get the other. An override file (`--config FILE.yaml`) holds
a subset of these fields; an unknown key is an error, not silently ignored.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator

METHODS = ("coher", "her", "hgg", "cher")
# Fields that never change a run's numbers (each is tested to give the same numbers either way, on a
# CPU learner: with a CUDA learner `collector` does, see its description) and pure bookkeeping:
# comparisons of runs' settings leave them out.
SAME_NUMBERS_FIELDS = ("parallel_grads", "grads_yield", "collector", "keep_checkpoints", "keep_shift_checkpoints")


class ConfigError(ValueError):
    """A bad override file or value; the message names the file and the key."""


class TrainConfig(BaseModel):
    """Every knob of one training run. Same (curriculum, config) -> same run."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    method: Literal["coher", "her", "hgg", "cher"] = Field(
        "coher", description="coher: start on stage 1 and shift at success >= delta; her: the paper's "
        "baseline, the same learner trained directly on the last stage; hgg / cher: the paper's other "
        "baselines (goal-selection plug-ins of this learner, coher_kit/methods), on the last stage")
    stage_shifts: bool | None = Field(
        None, description="train through the stages with COHER's shifts; None = only for method coher. "
        "True with hgg or cher combines them with the curriculum")
    seed: int = Field(0, ge=0, description="seeds torch, numpy and the envs")
    device: Literal["auto", "cpu", "cuda"] = Field("auto", description="learner device; auto = cuda when present")
    max_episodes: int | None = Field(None, gt=0, description="episode budget; None = until the last stage is passed")

    # --- networks and DDPG update (paper Table 2; code: params.yaml) ---
    hidden_sizes: tuple[int, ...] = Field((256, 256, 256), description="ReLU MLP widths of actor and critic")
    actor_lr: float = Field(1e-3, gt=0)
    critic_lr: float = Field(1e-3, gt=0)
    gamma: float = Field(0.98, gt=0, lt=1)
    polyak: float = Field(0.95, ge=0, le=1, description="target <- polyak * target + (1 - polyak) * main")
    action_l2: float = Field(1.0, ge=0, description="weight of mean(pi^2) in the actor loss")
    precision: Literal["fp32", "bf16"] = Field(
        "fp32", description="bf16: matrix products in bfloat16 (on a CPU through oneDNN for the whole "
        "process, acting included, where the CPU has bfloat16 instructions (avx512_bf16 / AMX; elsewhere a warning "
        "says the products stay fp32); on a GPU under autocast in the update); weights, losses and Adam stay fp32")
    cpu_linear: Literal["blas", "onednn"] = Field(
        "blas", description="the kernels of a CPU learner's fp32 linear layers (its products, forward and "
        "backward, and the acting's): torch's default (the BLAS it was built with: MKL on x86) or oneDNN's inner "
        "product. The same fp32 maths with other last bits, so the numbers of a run change. On an AMD EPYC with "
        "AVX-512 MKL keeps to its AVX2 kernels and oneDNN's ran about 2x faster (an update 1.4-1.7x, "
        "benchmarks/bench_update_flops.py; the throughput benchmark 2.3-2.6x SB3's instead of 1.7-1.9x, "
        "benchmarks/bench_train.py); elsewhere it may gain nothing. Ignored with precision bf16 and on a GPU")
    parallel_grads: bool = Field(
        True, description="compute the actor's and the critic's gradients of an update on two threads "
        "(both come from the pre-update networks, so the numbers are the same as one after the other). "
        "False for one core per run (sweeps with --workers = cores)")
    grads_yield: bool = Field(
        True, description="with parallel_grads and collector 'process': an update computes its gradients on "
        "one thread while the collector process is still playing its episode (that core is busy) and on two "
        "once it has finished. Same numbers; False = always two threads")
    clip_return: bool = Field(True, description="clip the target net's Q to [-1/(1-gamma), 0] (code)")
    batch_size: int = Field(256, gt=0)
    batches_per_episode: int = Field(20, gt=0, description="gradient batches after each training episode (code)")
    target_update: Literal["episode", "batch"] = Field(
        "episode", description="polyak step after each episode's batches (code) or after every batch")

    # --- replay (paper Table 2) ---
    buffer_episodes: int = Field(10_000, gt=0, description="replay capacity in episodes (Table 2: 10^4)")
    her_ratio: float = Field(0.8, ge=0, le=1, description="share of samples relabelled with a 'future' goal (k = 4)")
    prioritization: Literal["energy", "uniform"] = Field(
        "energy", description="episode sampling: energy-based prioritisation (Table 2) or uniform")
    energy_clip: float = Field(0.5, gt=0, description="EBP: per-transition energy clip (code: 0.5)")
    n_step: int = Field(
        1, ge=1, le=50, description="n-step targets (not in the paper or the code, which use 1): y = sum of the "
        "next n rewards under the (relabelled) goal, discounted, + gamma^n Q'(o_t+n); cut at the episode's "
        "end. Off-policy bias (the stored actions were exploratory); n-step HER as in Yang et al. 2021 (MHER)")
    n_step_max: bool = Field(
        False, description="with n_step > 1: the target is the larger of the n-step and the 1-step one. On "
        "deterministic dynamics the n-step return of the exploring behaviour bootstrapped with V* is a lower "
        "bound of Q*, so the max keeps its fast propagation without its pessimism (one more target-net pass "
        "over the 1-step next states); ignored with n_step 1")
    current_stage_share: float = Field(
        0.0, ge=0, le=1, description="share of each batch's episodes drawn from those played on the current "
        "stage, the rest from the whole buffer (not in the paper or the code, which draw from the whole buffer: "
        "0). After a shift the new stage's episodes are a small part of the carried-over buffer; a share "
        "makes the learner see them at once (as RLPD's symmetric sampling of online and offline data)")
    reward_threshold_scale: float = Field(
        1.0, gt=0, le=1, description="the training reward (HER's recomputed one) counts a goal as reached within "
        "this fraction of the env's distance threshold; test success and promotion keep the env's threshold "
        "(not in the paper or the code: 1). Below 1 the learner aims closer than the success radius, for "
        "policies that stop just outside it. Needs a reward that depends on |achieved - desired| only "
        "(Fetch-style sparse rewards): the displacement is divided by the scale before the env's compute_reward")

    # --- exploration (code: eps_act, std_act, warmup) ---
    random_eps: float = Field(0.3, ge=0, le=1, description="probability of a uniform random action")
    noise_std: float = Field(0.2, ge=0, description="Gaussian action noise, in action units ([-1, 1])")
    noise_color: float = Field(
        0.0, ge=0, le=2,
        description="exponent beta of the Gaussian action noise's power spectrum, 1/f^beta: 0 = white, a new "
        "draw at every step (paper and code); 1 = pink, 2 = red. Coloured noise (Eberhard et al. 2023, 'Pink "
        "noise is all you need') is drawn for a whole episode at its first step, one sequence per action "
        "dimension and env copy, with the same standard deviation noise_std; it drifts over many steps, so "
        "the gripper covers more of the table. The random actions (random_eps) stay independent per step")
    grasp_start_share: float = Field(
        0.0, ge=0.0, le=1.0, description="share of the training episodes (pick-and-place) that start with the "
        "cube already grasped, by a scripted grasp at reset; test episodes never do. 0 = none (the paper and "
        "the authors' code). An exploration aid: a policy that has never closed on the cube sees what lifting does")
    warmup_steps: int = Field(10_000, ge=0, description="random actions and no training until the replay holds this many steps (code)")

    # --- normaliser (code / OpenAI baselines) ---
    norm_clip: float = Field(5.0, gt=0)
    norm_eps: float = Field(1e-2, gt=0, description="minimum standard deviation")

    # --- evaluation and the COHER scheduler ---
    eval_every_episodes: int | None = Field(
        None, gt=0, description="training episodes between evaluations; None = the curriculum's value "
        "(50 in the shipped ones, as the code's cycles). The paper's Algorithm 1 tests after every episode: set 1")
    test_rollouts: int | None = Field(
        None, gt=0, description="deterministic test rollouts per evaluation; None = the curriculum's "
        "value (100, as the code; the paper's Algorithm 1 says 99)")
    test_envs: int | None = Field(
        None, gt=0, description="env copies in the learner's process that play the test rollouts together "
        "(one batched policy call per step; about 25% less time per evaluation than one copy). None = "
        "the training copies (num_envs worker processes when > 1)")
    promotion: Literal[">=", ">"] = Field(
        ">=", description="shift when success >= delta (paper Algorithm 1) or > delta (code)")
    eval_early_stop: bool = Field(
        True, description="end an evaluation's test rollouts as soon as the promotion decision is certain "
        "(enough failures that success < delta, or enough successes that success >= delta, whatever the "
        "rest give): the same decisions, shifts and episode counts as playing all of them. The logged "
        "success is then the rate over the rollouts played. false plays every rollout (smooth curves)")
    test_seeding: Literal["evaluation", "stream"] = Field(
        "evaluation", description="'evaluation': each evaluation's test tasks come from (seed, evaluation "
        "number) only, so they do not depend on how many rollouts earlier evaluations played, and the "
        "training tasks do not depend on the evaluations at all. 'stream': one stream of test tasks over "
        "the run, as runs started before 2026-12-24 (their config.yaml lacks the key and resumes so)")

    # --- HGG (Ren et al. 2019; their code's defaults) ---
    hgg_c: float = Field(3.0, ge=0, description="HGG: weight of the initial-state distance in the matching cost")
    hgg_L: float = Field(5.0, gt=0, description="HGG: Lipschitz constant of the value term")
    hgg_pool_size: int = Field(1000, gt=0, description="HGG: achieved trajectories kept for matching")
    hgg_goals_per_cycle: int = Field(50, gt=0, description="HGG: K goals matched at once (one per episode)")
    hgg_stages: tuple[int, ...] | None = Field(
        None, description="HGG: the stages (numbered from 0) whose training episodes get HGG's matched goals; "
        "on the others they get the stage's own goals (HGG still watches what they achieve). None = every "
        "stage. With stage_shifts, e.g. [0]: HGG on the open table only, plain COHER after the first shift")

    # --- CHER (Fang et al. 2019; their code's defaults) ---
    cher_candidates: int = Field(128, gt=1, description="CHER: relabelled candidate transitions per batch")
    cher_selected: int = Field(64, gt=0, description="CHER: transitions selected from them (CHER's batch size; "
                               "batch_size still sizes the normaliser batches)")
    cher_lambda_rate: float = Field(1e-4, ge=0, description="CHER: lambda = (1 + rate)^batches")

    @field_validator("hgg_stages")
    @classmethod
    def _hgg_stages_for_hgg(cls, v: tuple[int, ...] | None, info: ValidationInfo) -> tuple[int, ...] | None:
        if v is None:
            return v
        if info.data.get("method") != "hgg":
            raise ValueError(f"is for method hgg (this run's method is {info.data.get('method')})")
        if not v:
            raise ValueError("must name at least one stage (None = every stage); for no HGG goals use another method")
        if min(v) < 0 or len(set(v)) != len(v):
            raise ValueError(f"must be distinct stage numbers from 0, got {list(v)}")
        return tuple(sorted(v))

    @field_validator("cher_selected")
    @classmethod
    def _selected_from_the_candidates(cls, v: int, info: ValidationInfo) -> int:
        cand = info.data.get("cher_candidates")  # absent when it failed its own check
        if cand is not None and v > cand:
            raise ValueError(f"must not exceed cher_candidates ({cand}): CHER selects from them")
        return v

    # --- machinery ---
    num_envs: int = Field(2, gt=0, description="env copies stepped together (worker processes when > 1)")
    overlap_updates: bool = Field(
        False, description="a learner thread runs the previous round's gradient batches while the "
        "episodes of this round are played with a snapshot of the policy (one round of policy lag; "
        "still deterministic). With 2 cores use num_envs 1: one core steps, one learns. False = the "
        "code's order: the batches right after each episode")
    collector: Literal["thread", "process"] = Field(
        "thread", description="where the training episodes are played: in this process (with "
        "overlap_updates on a thread beside the learner's) or in a worker process that holds the env "
        "copies and a copy of the actor, sent with each episode (no interpreter lock shared with the "
        "learner; about 3 s to start; its copies step one after the other). Same numbers either way on "
        "a CPU learner; with device cuda the worker still acts on the CPU and the thread on the GPU, "
        "whose products differ in the last bits, so the runs part. "
        "Worth it with overlap_updates and few copies")
    torch_threads: int | None = Field(None, gt=0, description="torch CPU threads; None = half the cores (max 4)")
    checkpoint_every_episodes: int = Field(1000, gt=0, description="checkpoint cadence (also at each shift and at the end)")
    keep_checkpoints: int = Field(2, gt=0, description="newest checkpoints kept on disk")
    keep_shift_checkpoints: bool = Field(
        True, description="never delete the checkpoint written at a stage shift (the start of each stage, to "
        "fork a run there: benchmarks/fork_run.py); the others follow keep_checkpoints")


def load_overrides(path: Path) -> dict:
    """Read an override YAML file (a mapping of TrainConfig fields)."""
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a UTF-8 text file") from None
    except yaml.MarkedYAMLError as e:
        at = f":{e.problem_mark.line + 1}" if e.problem_mark is not None else ""
        raise ConfigError(f"{path}{at}: not valid YAML: {e.problem or e.context}") from None
    except (OSError, yaml.YAMLError) as e:
        first = (getattr(e, "strerror", None) or str(e)).splitlines()[0]
        raise ConfigError(f"{path}: cannot read override file: {first}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: an override file must be a mapping of config keys")
    return data


def build_config(overrides: dict | None = None, source: str = "config", **cli: object) -> TrainConfig:
    """Defaults < override file < command-line values (None = not given). Raises ConfigError."""
    values = dict(overrides or {})
    values.update({k: v for k, v in cli.items() if v is not None})
    try:
        return TrainConfig(**values)
    except ValidationError as e:
        err = e.errors()[0]
        key = ".".join(str(p) for p in err["loc"]) or "?"
        if err["type"] == "extra_forbidden":
            import difflib

            near = difflib.get_close_matches(key, list(TrainConfig.model_fields), n=1)
            hint = f"did you mean '{near[0]}'? " if near else ""
            known = ", ".join(TrainConfig.model_fields)
            raise ConfigError(f"{source}: unknown key '{key}' ({hint}known: {known})") from None
        raise ConfigError(f"{source}: {key}: {err['msg'].removeprefix('Value error, ')}") from None


def comparable_settings(config: dict, leave_out: tuple[str, ...] = ()) -> dict:
    """A run's config (its config.yaml, maybe written by an older version) as the settings to compare
    with another run's: every field, a missing one at its default, without the seed, the
    SAME_NUMBERS_FIELDS and `leave_out`."""
    drop = {"seed", *SAME_NUMBERS_FIELDS, *leave_out}
    return {k: v for k, v in {**TrainConfig().model_dump(mode="json"), **config}.items() if k not in drop}


def shifts_stages(cfg: TrainConfig) -> bool:
    """Whether a run moves through the stages (COHER) or trains on the last stage only."""
    return cfg.method == "coher" if cfg.stage_shifts is None else cfg.stage_shifts
