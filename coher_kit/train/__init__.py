"""DDPG + HER training with the COHER stage scheduler (paper Algorithm 1).

Parts, each tested on its own: `replay` (episodic buffer, HER "future" relabelling, energy-based
prioritisation), `normalizer`, `networks`, `ddpg` (the update, exploration), `scheduler` (pure
COHER state machine), `trainer` (the loop), `rundir` (run directory, checkpoints, resume),
`config` (every knob in sections, Table 2 defaults), `recipes` (named partial configs: paper,
fast), `runtime` (runtime profiles; `runtime.kernels`: oneDNN kernels, bf16, fused Adam), `envs` (the env interface, vectorised rollouts, tasks
from a curriculum file / FetchReach / the 2-D `toy` env), `api` and `commands` (the CLI).
"""

from typing import Literal, get_args

# The training methods, in one place for the config model and the command line's choices (this
# module stays light: `coher-kit --help` imports it).
Method = Literal["coher", "her", "hgg", "cher"]
METHODS: tuple[str, ...] = get_args(Method)
