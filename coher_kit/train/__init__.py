"""DDPG + HER training with the COHER stage scheduler (paper Algorithm 1).

Parts, each tested on its own: `replay` (episodic buffer, HER "future" relabelling, energy-based
prioritisation), `normalizer`, `networks`, `ddpg` (the update), `scheduler` (pure COHER state
machine), `trainer` (the loop), `rundir` (run directory, checkpoints, resume).
"""
