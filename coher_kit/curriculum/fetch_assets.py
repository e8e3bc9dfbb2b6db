"""Locate gymnasium-robotics' Fetch model (MIT licensed) and inline its `<include>` elements.

dm_control.mjcf parses every included file as a separate model, so `meshdir`/`texturedir` do not
reach them and includes nested in `<worldbody>` are not expanded (dm_control issues #111, #418).
Splicing the included files' children in place before parsing gives one self-contained XML tree.
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

from lxml import etree

# Which gymnasium-robotics scene each task starts from (envs/assets/fetch/<file>).
TASK_XML = {"push": "push.xml", "pick_and_place": "pick_and_place.xml", "reach": "reach.xml"}

ERR_NO_ROBOTICS = (
    "gymnasium-robotics is not installed: it ships the Fetch robot model "
    "(pip install gymnasium-robotics==1.4.2)"
)


def assets_root() -> Path:
    """`gymnasium_robotics/envs/assets`, found without importing the package (its import is slow)."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError(ERR_NO_ROBOTICS)
    root = Path(next(iter(spec.submodule_search_locations))) / "envs" / "assets"
    if not (root / "fetch" / "robot.xml").is_file():
        raise FileNotFoundError(f"{ERR_NO_ROBOTICS}; missing {root / 'fetch' / 'robot.xml'}")
    return root


def fetch_dir() -> Path:
    """Directory of the Fetch scene XML files (the model_dir for parsing)."""
    return assets_root() / "fetch"


def _inline(element: etree._Element, base: Path) -> None:
    for inc in list(element.iter("include")):
        child_tree = etree.parse(str(base / inc.get("file")))
        _inline(child_tree.getroot(), base)
        parent = inc.getparent()
        pos = list(parent).index(inc)
        for offset, child in enumerate(child_tree.getroot()):
            parent.insert(pos + offset, child)
        parent.remove(inc)


def inlined_xml(task: str) -> bytes:
    """The task's Fetch scene XML with every `<include>` replaced by the included file's children."""
    base = fetch_dir()
    tree = etree.parse(str(base / TASK_XML[task]))
    _inline(tree.getroot(), base)
    etree.strip_tags(tree.getroot(), etree.Comment)
    return etree.tostring(tree.getroot())


@functools.lru_cache(maxsize=None)
def scene_names(task: str) -> frozenset[str]:
    """Names of the bodies, geoms and sites of the task's Fetch scene: an obstacle may not reuse
    one (the compiler refuses it; `validate` says so first). Read with lxml, no MuJoCo import."""
    root = etree.fromstring(inlined_xml(task))
    return frozenset(el.get("name") for tag in ("body", "geom", "site") for el in root.iter(tag) if el.get("name"))
