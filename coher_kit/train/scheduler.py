"""The COHER stage scheduler: a small pure state machine (paper Algorithm 1).

Every `eval_every` training episodes the trainer measures test success on the current stage and
calls `record`. COHER shifts to the next stage when success >= delta of the current stage (the
paper; the code uses a strict >), and finishes when the last stage is passed. The `her`
baseline starts on the last stage. A budget of episodes ends the run early. Nothing here touches
an env or a network.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal


@dataclass(frozen=True)
class SchedulerState:
    """Where a run stands. episodes: training episodes so far (all stages)."""

    stage: int
    episodes: int = 0
    evaluations: int = 0
    evaluated_at: int = 0  # episodes at the last evaluation (0 before the first)
    finished: bool = False
    reason: str = ""  # "passed" (last stage passed) or "budget"


@dataclass(frozen=True)
class Shift:
    """A stage transition: after `episodes` training episodes success on `from_stage` was `success`.

    to_stage is None when the last stage was passed (the run is solved).
    """

    episodes: int
    from_stage: int
    to_stage: int | None
    success: float


@dataclass(frozen=True)
class StageScheduler:
    deltas: tuple[float, ...]
    eval_every: int
    max_episodes: int | None = None
    method: Literal["coher", "her"] = "coher"
    promotion: Literal[">=", ">"] = ">="

    def __post_init__(self) -> None:
        if not self.deltas:
            raise ValueError("a curriculum needs at least one stage")
        if self.method not in ("coher", "her"):
            raise ValueError(f"unknown method '{self.method}' (coher or her)")
        if self.eval_every <= 0:
            raise ValueError("eval_every must be positive")

    def start(self) -> SchedulerState:
        return SchedulerState(stage=0 if self.method == "coher" else len(self.deltas) - 1)

    def add_episodes(self, state: SchedulerState, n: int) -> SchedulerState:
        """Count n finished training episodes; stops at the budget."""
        state = replace(state, episodes=state.episodes + n)
        if not state.finished and self.max_episodes is not None and state.episodes >= self.max_episodes:
            state = replace(state, finished=True, reason="budget")
        return state

    def evaluation_due(self, state: SchedulerState) -> bool:
        """True when the episodes crossed a multiple of eval_every since the last evaluation.

        Counted from the episodes, not the number of evaluations: an extra evaluation (the one at a
        budget, before a resume with a larger one) does not push the later ones back."""
        return state.episodes // self.eval_every > state.evaluated_at // self.eval_every

    def passes(self, success: float, stage: int) -> bool:
        delta = self.deltas[stage]
        return success >= delta if self.promotion == ">=" else success > delta

    def settled(self, state: SchedulerState, lower: float, upper: float) -> bool | None:
        """With the success rate known to lie in [lower, upper] (test rollouts still unplayed): True
        when promotion is certain, False when it is out of reach, None while it is open."""
        if self.passes(lower, state.stage):
            return True
        return None if self.passes(upper, state.stage) else False

    def restore(self, saved: dict) -> SchedulerState:
        """The state of a checkpoint (dataclasses.asdict of a SchedulerState)."""
        return SchedulerState(**saved)

    def record(self, state: SchedulerState, success: float) -> tuple[SchedulerState, Shift | None]:
        """Apply one evaluation's success rate (0..1) on the current stage."""
        state = replace(state, evaluations=state.evaluations + 1, evaluated_at=state.episodes)
        if not self.passes(success, state.stage):
            return state, None
        last = len(self.deltas) - 1
        if state.stage == last:
            return replace(state, finished=True, reason="passed"), Shift(state.episodes, last, None, success)
        shift = Shift(state.episodes, state.stage, state.stage + 1, success)
        # a shift at the budget still ends the run: the budget is a hard limit
        return replace(state, stage=state.stage + 1), shift
