"""Continuous difficulty (`train --difficulty auto`): one knob s in [0, 1] instead of fixed stages.

The run trains on the curriculum's last stage with every obstacle at the fraction s of its final
size (coher_kit.curriculum.scaling, the rule of `curriculum generate --strategy grow`; s = 0 is
the open table). Every `eval_every` training episodes the trainer measures test success at the
current s and calls `record`:

* success >= delta: at s = 1 the run is solved; below it s rises by `step` (at most to 1);
* the first evaluation after a raise finds success below `collapse * delta` (default: half of
  delta): the raise was too large. The step halves (not below `min_step`) and s goes back to the
  last s that passed; from there the next pass raises it by the smaller step;
* otherwise s stays and training goes on.

A pure state machine like coher_kit.train.scheduler, with the same cadence and budget rules (it
delegates them to a one-stage StageScheduler); nothing here touches an env or a network. Steps
halve from 1/4, so every s is a multiple of a power of two and exact in floating point.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

from coher_kit.train.scheduler import Shift, StageScheduler

RAISED, COLLAPSED = "raised", "collapsed"


@dataclass(frozen=True)
class DifficultyState:
    """Where a run stands. stage: the curriculum stage trained on (its last); s: the obstacles'
    scale now; step: the next raise; passed_s: the last s whose evaluation reached delta (None
    before the first pass); raised: s was raised and not evaluated since."""

    stage: int
    s: float = 0.0
    step: float = 0.25
    passed_s: float | None = None
    raised: bool = False
    episodes: int = 0
    evaluations: int = 0
    evaluated_at: int = 0
    finished: bool = False
    reason: str = ""  # "passed" (s = 1 passed) or "budget"


@dataclass(frozen=True)
class DifficultyScheduler:
    """delta: promotion threshold of the stage trained on; stage: its index (the last)."""

    delta: float
    stage: int
    eval_every: int
    max_episodes: int | None = None
    start_step: float = 0.25
    min_step: float = 1 / 64
    collapse: float = 0.5
    promotion: Literal[">=", ">"] = ">="
    _cadence: StageScheduler = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not 0 < self.min_step <= self.start_step <= 1:
            raise ValueError(f"steps must satisfy 0 < min_step <= start_step <= 1, got {self.min_step} and {self.start_step}")
        if not 0 <= self.collapse <= 1:
            raise ValueError(f"collapse must be in [0, 1], got {self.collapse}")
        cadence = StageScheduler(deltas=(self.delta,), eval_every=self.eval_every, max_episodes=self.max_episodes,
                                 promotion=self.promotion)
        object.__setattr__(self, "_cadence", cadence)

    def start(self) -> DifficultyState:
        return DifficultyState(stage=self.stage, step=self.start_step)

    def restore(self, saved: dict) -> DifficultyState:
        """The state of a checkpoint (dataclasses.asdict of a DifficultyState)."""
        return DifficultyState(**saved)

    def add_episodes(self, state: DifficultyState, n: int) -> DifficultyState:
        return self._cadence.add_episodes(state, n)

    def evaluation_due(self, state: DifficultyState) -> bool:
        return self._cadence.evaluation_due(state)

    def passes(self, success: float, stage: int | None = None) -> bool:
        return self._cadence.passes(success, 0)

    def collapsed(self, state: DifficultyState, success: float) -> bool:
        """Whether `success` at the first evaluation after a raise means the raise was too large."""
        return state.raised and success < self.collapse * self.delta

    def settled(self, state: DifficultyState, lower: float, upper: float) -> bool | None:
        """With the success rate known to lie in [lower, upper] (test rollouts still unplayed):
        True when it passes whatever the rest give; False when it fails and the collapse test has
        one answer over the whole range; None while either is open."""
        if self.passes(lower):
            return True
        if self.passes(upper) or self.collapsed(state, lower) != self.collapsed(state, upper):
            return None
        return False

    def record(self, state: DifficultyState, success: float) -> tuple[DifficultyState, Shift | None]:
        """Apply one evaluation's success rate (0..1) at the current s. The Shift is the final
        pass (to_stage None) only; changes of s are read off the states (`change`)."""
        state = replace(state, evaluations=state.evaluations + 1, evaluated_at=state.episodes)
        if self.passes(success):
            if state.s >= 1.0:
                return replace(state, raised=False, finished=True, reason="passed"), Shift(
                    state.episodes, self.stage, None, success)
            return replace(state, s=min(1.0, state.s + state.step), passed_s=state.s, raised=True), None
        if self.collapsed(state, success):
            back = state.passed_s if state.passed_s is not None else 0.0
            return replace(state, s=back, step=max(self.min_step, state.step / 2), raised=False), None
        return replace(state, raised=False), None

    @staticmethod
    def change(before: DifficultyState, after: DifficultyState, success: float) -> dict | None:
        """The `difficulty` event of one evaluation that changed s (None when s stayed)."""
        if after.s == before.s:
            return None
        return {"event": "difficulty", "episodes": after.episodes, "reason": RAISED if after.s > before.s else COLLAPSED,
                "s_from": before.s, "s": after.s, "step": after.step, "success": success}
