"""The cube and goal sampler, kept here for imports of its old place: it lives in
`coher_kit.curriculum.sampling` (pure numpy, shared by `validate` and the env)."""

from coher_kit.curriculum.sampling import (  # noqa: F401
    BATCH,
    CONTACT_MARGIN_M,
    ERR_BLOCKED,
    MAX_BATCHES,
    REACH_GOAL_CLEARANCE_M,
    Boxes,
    PointSampler,
    SamplingError,
    describe,
    stage_samplers,
)
