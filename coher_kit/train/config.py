"""Training configuration: one frozen model, defaults from the COHER paper (Table 2) and the authors' code.

Sources: paper Table 2 / Algorithm 1 ("Table 2", "the paper"), the authors' published code
erdiphd/COHER, folder code/coher (a fork of the HGG code; "the authors' code"). Where the two differ
the field says which one the default follows. The fields are flat (a YAML file or a run's
config.yaml is one mapping) and grouped into SECTIONS; `section_of` names a field's section and
`coher-kit config show` prints a config by section. An override file (`--config FILE.yaml`) holds a
subset of these fields; an unknown key is an error, not silently ignored. Named partial configs
(recipes) are in coher_kit/train/recipes, the runtime profiles in coher_kit/train/runtime.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator, model_validator

from coher_kit.train import METHODS, Method  # noqa: F401 - METHODS re-exported for its users

SECTIONS = {
    "run": "what is trained, on what, for how long",
    "agent": "the DDPG learner: networks, update, targets, normaliser",
    "replay": "what the learner's batches are drawn from",
    "exploration": "how the training episodes act",
    "evaluation": "the test rollouts and the COHER scheduler",
    "methods": "settings of one method each (the others ignore them)",
    "runtime": "how one run uses the machine (a runtime profile, coher_kit/train/runtime)",
    "checkpoints": "what is saved to resume and fork a run",
}
# Fields that never change a run's numbers (each is tested to give the same numbers either way, on a
# CPU learner: with a CUDA learner `collector` does, see its description) and pure bookkeeping:
# comparisons of runs' settings leave them out.
SAME_NUMBERS_FIELDS = ("parallel_grads", "grads_yield", "collector", "keep_checkpoints", "keep_shift_checkpoints")
CHER_GAMMA = 0.99  # the authors' CHER code: gamma = 1 - 1/T, for the 100-step episodes of push and pick and place
POOL_TOO_SMALL = ("hgg_pool_size ({pool}) is smaller than hgg_goals_per_cycle ({k}): HGG matches each goal of a "
                  "cycle to a distinct trajectory of the pool")
DEMO_BATCH_TOO_LARGE = ("demo_batch_size ({d}; None is an eighth of batch_size) must be smaller than batch_size "
                        "({b}): the demonstrations' transitions are part of each gradient batch")
HOLD_WITHOUT_GRASPS = ("grasp_hold_steps ({k}) holds the fingers of grasped starts closed, but grasp_start_share is 0: "
                       "no training episode starts grasped")


class ConfigError(ValueError):
    """A bad override file or value; the message names the file and the key."""


def _f(section: str, default, description: str, **kw):
    """A TrainConfig field in `section` (recorded in its JSON schema as "section")."""
    return Field(default, description=description, json_schema_extra={"section": section}, **kw)


def _stage_list(v: tuple[int, ...]) -> tuple[int, ...]:
    if min(v, default=0) < 0 or len(set(v)) != len(v):
        raise ValueError(f"must be distinct stage numbers from 0, got {list(v)}")
    return tuple(sorted(v))


class TrainConfig(BaseModel):
    """Every knob of one training run, grouped into SECTIONS. Same (curriculum, config) -> same run."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    # --- run ---
    method: Literal["coher", "her", "hgg", "cher"] = _f(
        "run", "coher", "coher: train through the curriculum's stages, shifting at test success >= delta (the paper); "
        "her, hgg, cher: the paper's baselines, trained on the last stage (hgg and cher are plug-ins of this learner)")
    stage_shifts: bool | None = _f(
        "run", None, "train through the stages with COHER's shifts; None = only for method coher. True with hgg or "
        "cher combines them with the curriculum")
    seed: int = _f("run", 0, "seeds torch, numpy and the envs: the same (curriculum, config, seed) gives the same run",
                   ge=0)
    device: Literal["auto", "cpu", "cuda"] = _f("run", "auto", "the learner's device; auto = cuda when torch sees one")
    max_episodes: int | None = _f("run", None, "training-episode budget; None = until the last stage is passed", gt=0)

    # --- agent (paper Table 2; the authors' code: params.yaml) ---
    hidden_sizes: tuple[int, ...] = _f("agent", (256, 256, 256), "ReLU MLP widths of actor and critic (Table 2: 3 x 256)")
    actor_lr: float = _f("agent", 1e-3, "Adam learning rate of the actor (Table 2)", gt=0)
    critic_lr: float = _f("agent", 1e-3, "Adam learning rate of the critic (Table 2)", gt=0)
    gamma: float = _f(
        "agent", 0.98, "discount factor (Table 2: 0.98). Method cher: 0.99 unless given, the authors' CHER code's "
        "1 - 1/T for the 100-step episodes of push and pick and place", gt=0, lt=1)
    polyak: float = _f("agent", 0.95, "target <- polyak * target + (1 - polyak) * main (Table 2)", ge=0, le=1)
    action_l2: float = _f("agent", 1.0, "weight of mean(pi^2) in the actor loss (the authors' code)", ge=0)
    clip_return: bool = _f("agent", True, "clip the target nets' Q to the return range [-1/(1-gamma), 0] (the authors' "
                           "code)")
    batch_size: int = _f("agent", 256, "transitions per gradient batch (Table 2)", gt=0)
    batches_per_episode: int = _f("agent", 20, "gradient batches after each training episode (the authors' code)", gt=0)
    target_update: Literal["episode", "batch"] = _f(
        "agent", "episode", "when the target nets take their polyak step: after each episode's batches (the authors' "
        "code) or after every batch")
    n_step: int = _f(
        "agent", 1, "critic targets from the next n rewards under the (relabelled) goal plus gamma^n Q' of the "
        "observation n steps on, cut at the episode's end (n-step HER, Yang et al. 2021). The paper and the code: 1",
        ge=1, le=50)
    n_step_max: bool = _f(
        "agent", False, "with n_step > 1: the target is the larger of the n-step and the 1-step one (not in the paper "
        "or the code)")
    norm_clip: float = _f("agent", 5.0, "normalised inputs are clipped to +-norm_clip (the authors' code)", gt=0)
    norm_eps: float = _f("agent", 1e-2, "the normaliser's minimum standard deviation (the authors' code)", gt=0)

    # --- replay (paper Table 2) ---
    buffer_episodes: int = _f("replay", 10_000, "replay capacity in episodes (Table 2: 10^4)", gt=0)
    her_ratio: float = _f("replay", 0.8, "share of samples relabelled with a 'future' achieved goal (Table 2: k = 4)",
                          ge=0, le=1)
    prioritization: Literal["energy", "uniform"] = _f(
        "replay", "energy", "episode sampling: energy-based prioritisation (Table 2) or uniform. Method cher: uniform "
        "unless given, as the original CHER")
    energy_clip: float = _f("replay", 0.5, "EBP: the clip of each transition's energy (the authors' code)", gt=0)
    current_stage_share: float = _f(
        "replay", 0.0, "share of each batch's episodes drawn from those played on the current stage, the rest from "
        "the whole buffer, as RLPD's symmetric sampling (the paper and the code: 0, the whole buffer)", ge=0, le=1)
    reward_threshold_scale: float = _f(
        "replay", 1.0, "the training reward (HER's recomputed one) counts a goal as reached within this fraction of "
        "the env's distance threshold; test success and promotion keep the env's (the paper and the code: 1). Needs a "
        "reward of |achieved - desired| only (Fetch-style)", gt=0, le=1)

    demo_episodes: int = _f(
        "replay", 0, "scripted pick-and-place demonstrations (coher_kit/train/demos.py) played on the first stage "
        "before training and kept in a buffer of their own for the whole run, relabelled by HER like the rest "
        "(Nair et al. 2018; the OpenAI baselines HER code: 100; the paper and the authors' code: 0)", ge=0)
    demo_stages: Literal["first", "each"] = _f(
        "replay", "first", "with demo_episodes: first = played once, on the first stage without its obstacles, carried "
        "straight, for every stage; each = on every stage with its obstacles, carried around them (demos.py "
        "CarryPlanner), each stage's batches taking its own")
    demo_batch_size: int | None = _f(
        "replay", None, "with demo_episodes: transitions of each gradient batch drawn from the demonstrations, out of "
        "batch_size (method cher: added to the cher_selected it selects); None = an eighth of batch_size "
        "(cher_selected), the baselines HER code's share (128 of 1,024)", gt=0)
    bc_weight: float = _f(
        "agent", 7.8, "with demo_episodes: weight of the behaviour-cloning loss, the squared difference of the "
        "actor's and the demonstrated actions summed over the batch's demonstration transitions, beside "
        "-mean(Q) (the baselines HER code: 0.0078 / 0.001)", ge=0)
    q_filter: bool = _f(
        "agent", True, "with demo_episodes: clone a demonstrated action only where the critic rates it above the "
        "actor's (Nair et al. 2018's Q-filter)")

    # --- exploration (the authors' code: eps_act, std_act, warmup) ---
    random_eps: float = _f("exploration", 0.3, "probability of a uniform random action (the authors' code)", ge=0, le=1)
    noise_std: float = _f("exploration", 0.2, "Gaussian action noise in action units [-1, 1] (the authors' code)", ge=0)
    noise_color: float = _f(
        "exploration", 0.0, "exponent beta of the Gaussian noise's 1/f^beta spectrum, drawn for a whole episode: 0 = "
        "white, a new draw every step (the paper and the code), 1 = pink, 2 = red (Eberhard et al. 2023)", ge=0, le=2)
    grasp_start_share: float = _f(
        "exploration", 0.0, "share of the training episodes (pick-and-place) that start with the cube already grasped, "
        "by a scripted grasp at reset; test episodes never do (the paper and the authors' code: 0)", ge=0.0, le=1.0)
    grasp_hold_steps: int = _f(
        "exploration", 0, "training episodes that start grasped (grasp_start_share) keep the fingers' command closed "
        "(-1) for their first this many steps, whatever the policy, its noise or a random action say; the replay "
        "stores the command played (the paper and the authors' code: 0)", ge=0)
    warmup_steps: int = _f("exploration", 10_000, "random actions and no training until the replay holds this many "
                           "steps (the authors' code)", ge=0)

    # --- evaluation and the COHER scheduler ---
    eval_every_episodes: int | None = _f(
        "evaluation", None, "training episodes between evaluations; None = the curriculum's value (50 in the shipped "
        "ones, as the code's cycles; the paper's Algorithm 1 tests after every episode: 1)", gt=0)
    test_rollouts: int | None = _f(
        "evaluation", None, "deterministic test rollouts per evaluation; None = the curriculum's value (100, as the "
        "code; the paper's Algorithm 1 says 99)", gt=0)
    promotion: Literal[">=", ">"] = _f(
        "evaluation", ">=", "shift when success >= delta (the paper's Algorithm 1) or > delta (the authors' code)")
    eval_early_stop: bool = _f(
        "evaluation", True, "end an evaluation's test rollouts once the promotion decision is certain: the same "
        "decisions, shifts and episode counts as playing all; the logged success is then the rate over those "
        "played. False plays every rollout (smooth curves)")
    test_seeding: Literal["evaluation", "stream"] = _f(
        "evaluation", "evaluation", "'evaluation': each evaluation's test tasks come from (seed, evaluation number) "
        "only, so neither they nor the training tasks depend on earlier evaluations. 'stream': one stream of test "
        "tasks over the run, as runs started before 2026-12-24 (their config.yaml lacks the key and resumes so)")

    difficulty: Literal["stages", "auto"] = _f(
        "evaluation", "stages", "stages: the curriculum's stages with COHER's shifts. auto (method coher): the last "
        "stage only, its obstacles scaled by one knob s in [0, 1] that rises when test success reaches delta "
        "(coher_kit/train/difficulty.py; not in the paper)")
    difficulty_step: float = _f("evaluation", 0.25, "difficulty auto: the first raise of s; halved at each collapse",
                                gt=0, le=1)
    difficulty_min_step: float = _f("evaluation", 1 / 64, "difficulty auto: the step never halves below this", gt=0, le=1)
    difficulty_collapse: float = _f(
        "evaluation", 0.5, "difficulty auto: success below this fraction of delta at the first evaluation after a "
        "raise is a collapse: the step halves and s goes back to the last s that passed", ge=0, le=1)

    # --- per-method settings ---
    coher_hgg_stages: tuple[int, ...] = _f(
        "methods", (), "method coher: the stages (from 0) whose training episodes explore towards HGG's matched goals "
        "(Ren et al. 2019) instead of the stage's own; empty = none, COHER as in the paper")
    hgg_c: float = _f("methods", 3.0, "HGG: weight of the initial-state distance in the matching cost (HGG's code)", ge=0)
    hgg_L: float = _f("methods", 5.0, "HGG: Lipschitz constant of the value term (HGG's code)", gt=0)
    hgg_pool_size: int = _f("methods", 1000, "HGG: achieved trajectories kept for matching (HGG's code)", gt=0)
    hgg_goals_per_cycle: int = _f("methods", 50, "HGG: K goals matched at once, one per episode (HGG's code)", gt=0)
    hgg_stages: tuple[int, ...] | None = _f(
        "methods", None, "method hgg with stage_shifts: the stages (from 0) whose training episodes get HGG's goals, "
        "the others the stage's own (HGG still watches what they achieve); None = every stage")
    cher_candidates: int = _f("methods", 128, "CHER: relabelled candidate transitions per batch (CHER's code)", gt=1)
    cher_selected: int = _f("methods", 64, "CHER: transitions selected from them, CHER's batch size (CHER's code); "
                            "batch_size still sizes the normaliser batches", gt=0)
    cher_lambda_rate: float = _f("methods", 1e-4, "CHER: lambda = (1 + rate)^batches (CHER's code)", ge=0)

    # --- runtime (a runtime profile; coher_kit/train/runtime) ---
    num_envs: int = _f("runtime", 2, "env copies stepped together (worker processes when > 1). Changes the numbers: "
                       "the order of episodes and updates", gt=0)
    collector: Literal["thread", "process"] = _f(
        "runtime", "thread", "where the training episodes are played: in this process or in a worker process that "
        "holds the env copies and a copy of the actor. The same numbers on a CPU learner (a CUDA learner's thread "
        "acts on the GPU, the worker on the CPU)")
    overlap_updates: bool = _f(
        "runtime", False, "a learner thread runs the previous round's gradient batches while this round is played "
        "with a snapshot of the policy. Changes the numbers (one round of policy lag); False = the authors' order")
    parallel_grads: bool = _f("runtime", True, "compute an update's actor and critic gradients on two threads (both "
                              "from the pre-update networks: the same numbers)")
    grads_yield: bool = _f("runtime", True, "with parallel_grads and collector 'process': one gradient thread while "
                           "the collector's episode plays, two once it has finished (the same numbers)")
    torch_threads: int | None = _f("runtime", None, "torch CPU threads; None = half the cores (at most 4)", gt=0)
    test_envs: int | None = _f(
        "runtime", None, "env copies in the learner's process that play the test rollouts together, with their own "
        "stream of test tasks; None = the training copies. Changes the numbers (other test tasks)", gt=0)
    cpu_linear: Literal["auto", "blas", "onednn"] = _f(
        "runtime", "blas", "CPU fp32 linear-layer kernels: torch's BLAS (MKL on x86), oneDNN's, or auto (the "
        "runtime profiles'): the faster in a probe here, fixed when a run starts. Same maths, other last bits, "
        "so other numbers; ignored with bf16 and on a GPU")
    precision: Literal["fp32", "bf16"] = _f(
        "runtime", "fp32", "bf16: matrix products in bfloat16 (on a CPU process-wide through oneDNN, where the CPU "
        "has bfloat16 instructions; on a GPU under autocast); weights, losses and Adam stay fp32. Changes the numbers")

    # --- checkpoints ---
    checkpoint_every_episodes: int = _f("checkpoints", 1000, "checkpoint cadence in episodes (also at each shift and "
                                        "at the end)", gt=0)
    keep_checkpoints: int = _f("checkpoints", 2, "the newest checkpoints kept on disk", gt=0)
    keep_shift_checkpoints: bool = _f(
        "checkpoints", True, "never delete the checkpoint written at a stage shift (the start of each stage, to fork "
        "a run there); the others follow keep_checkpoints")

    @model_validator(mode="before")
    @classmethod
    def _method_defaults(cls, data):
        """Method cher follows the authors' CHER where a value is not given: gamma 0.99, uniform replay."""
        if isinstance(data, dict) and data.get("method") == "cher":
            data = {"gamma": CHER_GAMMA, "prioritization": "uniform", **data}
        return data

    @field_validator("hgg_stages")
    @classmethod
    def _hgg_stages_for_hgg(cls, v: tuple[int, ...] | None, info: ValidationInfo) -> tuple[int, ...] | None:
        if v is None:
            return v
        if info.data.get("method") != "hgg":
            raise ValueError(f"is for method hgg (this run's method is {info.data.get('method')}); "
                             "method coher takes coher_hgg_stages")
        if not v:
            raise ValueError("must name at least one stage (None = every stage); for no HGG goals use another method")
        return _stage_list(v)

    @field_validator("difficulty")
    @classmethod
    def _difficulty_for_coher(cls, v: str, info: ValidationInfo) -> str:
        if v == "auto" and info.data.get("method") != "coher":
            raise ValueError(f"auto is for method coher (this run's method is {info.data.get('method')})")
        return v

    @field_validator("coher_hgg_stages")
    @classmethod
    def _coher_hgg_stages(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        return _stage_list(v)

    @field_validator("cher_selected")
    @classmethod
    def _selected_from_the_candidates(cls, v: int, info: ValidationInfo) -> int:
        cand = info.data.get("cher_candidates")  # absent when it failed its own check
        if cand is not None and v > cand:
            raise ValueError(f"must not exceed cher_candidates ({cand}): CHER selects from them")
        return v

    @model_validator(mode="after")
    def _pool_holds_a_cycle(self) -> "TrainConfig":
        if self.hgg_pool_size < self.hgg_goals_per_cycle:
            raise ValueError(POOL_TOO_SMALL.format(pool=self.hgg_pool_size, k=self.hgg_goals_per_cycle))
        if self.grasp_hold_steps > 0 and self.grasp_start_share == 0:
            raise ValueError(HOLD_WITHOUT_GRASPS.format(k=self.grasp_hold_steps))
        if self.demo_episodes > 0 and self.method != "cher" and demo_batch(self) >= self.batch_size:
            raise ValueError(DEMO_BATCH_TOO_LARGE.format(d=demo_batch(self), b=self.batch_size))
        return self


def section_of(name: str) -> str:
    """The section of a TrainConfig field (a key of SECTIONS)."""
    return TrainConfig.model_fields[name].json_schema_extra["section"]


def by_section(values: dict) -> dict[str, dict]:
    """A config's values (field -> value) grouped by section, in SECTIONS' and the fields' order."""
    out: dict[str, dict] = {name: {} for name in SECTIONS}
    for key in TrainConfig.model_fields:
        if key in values:
            out[section_of(key)][key] = values[key]
    return {k: v for k, v in out.items() if v}


def demo_batch(cfg: TrainConfig) -> int:
    """Transitions of each gradient batch from the demonstrations (demo_batch_size; None: an eighth of
    batch_size, of cher_selected for method cher, whose selection they are added to)."""
    if cfg.demo_batch_size is not None:
        return cfg.demo_batch_size
    return max(1, (cfg.cher_selected if cfg.method == "cher" else cfg.batch_size) // 8)


def hgg_goal_stages(cfg: TrainConfig) -> tuple[int, ...] | None:
    """The stages whose training episodes get HGG's goals: None = every stage, () = none."""
    if cfg.method == "hgg":
        return cfg.hgg_stages
    return cfg.coher_hgg_stages if cfg.method == "coher" else ()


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


def parse_sets(items: list[str] | None) -> dict:
    """`--set KEY=VALUE` options as config values, each VALUE read as YAML (3, 0.5, true, [0]).
    Raises ConfigError naming the malformed one."""
    import yaml

    out = {}
    for item in items or []:
        key, eq, text = item.partition("=")
        if not eq or not key.strip():
            raise ConfigError(f"--set {item}: expected KEY=VALUE, e.g. --set n_step=3")
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ConfigError(f"--set {item}: the value is not valid YAML") from None
    return out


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
        message = err["msg"].removeprefix("Value error, ")
        raise ConfigError(f"{source}: {key}: {message}" if err["loc"] else f"{source}: {message}") from None


def comparable_settings(config: dict, leave_out: tuple[str, ...] = ()) -> dict:
    """A run's config (its config.yaml, maybe written by an older version) as the settings to compare
    with another run's: every field, a missing one at its default, without the seed, the
    SAME_NUMBERS_FIELDS and `leave_out`."""
    drop = {"seed", *SAME_NUMBERS_FIELDS, *leave_out}
    defaults = TrainConfig(method=config.get("method", "coher")).model_dump(mode="json")  # cher has its own
    return {k: v for k, v in {**defaults, **config}.items() if k not in drop}


def shifts_stages(cfg: TrainConfig) -> bool:
    """Whether a run moves through the stages (COHER) or trains on the last stage only."""
    return cfg.method == "coher" if cfg.stage_shifts is None else cfg.stage_shifts
