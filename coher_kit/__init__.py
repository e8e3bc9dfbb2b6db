"""coher-kit: author, check, preview and train environment curricula (COHER) for robot manipulation.

The Python API is two functions (the command line is `coher-kit --help`):

* `make_env(curriculum, stage=0)`: the Fetch-style gymnasium goal env of a curriculum file, on a
  stage given by number or name;
* `load_policy(run_dir, which="final")`: the trained policy of a run directory; `.act(obs)` gives
  the action for one observation dict.

The gymnasium id `coher_kit/Stage-v0` is registered when `coher_kit.sim` is imported, when this
package is imported after gymnasium, and by `gymnasium.make("coher_kit:coher_kit/Stage-v0", ...)`
in a fresh interpreter (gymnasium >= 1.0 loads no plugins by itself: the `module:` prefix of the
id names the package that registers it).
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

__version__ = "0.1.0"
__all__ = ["__version__", "load_policy", "make_env"]

if TYPE_CHECKING:
    from coher_kit.api import load_policy, make_env

if "gymnasium" in sys.modules:  # registering needs gymnasium, too slow to import for `validate`
    from coher_kit.sim import register as _register

    _register()


def __getattr__(name: str):
    # the API's modules load torch and MuJoCo: imported on first use, not with the package
    if name in ("load_policy", "make_env"):
        from coher_kit import api

        return getattr(api, name)
    raise AttributeError(f"module 'coher_kit' has no attribute {name!r}")
