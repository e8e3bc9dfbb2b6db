"""The Fetch model's files, kept here for imports of its old place: the code lives in
`coher_kit.curriculum.fetch_assets` (lxml only), which `validate` reads without MuJoCo."""

from coher_kit.curriculum.fetch_assets import (  # noqa: F401
    ERR_NO_ROBOTICS,
    TASK_XML,
    assets_root,
    fetch_dir,
    inlined_xml,
    scene_names,
)
