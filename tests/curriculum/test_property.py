"""Property tests: random YAML documents and random mutations of the shipped curricula never
raise anything out of the loader; every problem carries a file line."""

from __future__ import annotations

from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coher_kit.curriculum.loader import check_file
from coher_kit.curriculum.yaml_source import parse_yaml_bytes

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = [ROOT / "curricula" / n for n in ("push.yaml", "pick_and_place.yaml", "reach_wall.yaml")]
KEYS = ["name", "task", "stages", "delta", "add", "remove", "obstacles", "size_m", "pos_m", "x_m", "goal", "object"]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.sampled_from(["push", "reach", ".nan", "-.inf", "~", "0.9"]),
)
documents = st.recursive(
    scalars,
    lambda kids: st.one_of(
        st.lists(kids, max_size=5),
        st.dictionaries(st.one_of(st.sampled_from(KEYS), st.text(max_size=8)), kids, max_size=6),
    ),
    max_leaves=40,
)


def _check(tmp_path, data: bytes):
    f = tmp_path / "c.yaml"
    f.write_bytes(data)
    cur, problems = check_file(f)
    assert (cur is None) == any(p.severity == "error" for p in problems)
    for p in problems:
        assert p.line >= 1 and p.file == str(f)
        assert "\n" not in p.format() and p.path


settings_ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@settings_
@given(documents)
def test_random_documents(tmp_path, doc):
    _check(tmp_path, yaml.safe_dump(doc).encode())


@settings_
@given(st.sampled_from(SHIPPED), st.data())
def test_text_mutations_of_shipped_files(tmp_path, path, data):
    text = bytearray(path.read_bytes())
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(["delete", "insert", "replace", "truncate"]))
        i = data.draw(st.integers(0, max(len(text) - 1, 0)))
        if op == "delete":
            del text[i : i + data.draw(st.integers(1, 40))]
        elif op == "insert":
            text[i:i] = data.draw(st.sampled_from([b":", b"-", b"[", b"&a", b"*a", b"\t", b" ", b"\n", b"\x00", b"\xff", b"!!x ", b"<<: "]))
        elif op == "replace" and text:
            text[i] = data.draw(st.integers(0, 255))
        else:
            del text[i:]
    _check(tmp_path, bytes(text))


@settings_
@given(st.sampled_from(SHIPPED), st.data())
def test_value_mutations_of_shipped_files(tmp_path, path, data):
    doc = yaml.safe_load(path.read_text())
    container, key, node = None, None, doc
    for _ in range(data.draw(st.integers(1, 5))):  # walk down to a random place
        if not isinstance(node, (dict, list)) or not node:
            break
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        container, key = node, data.draw(st.sampled_from(keys))
        node = container[key]
    if container is not None:
        container[key] = data.draw(documents)  # replace the value reached with random data
    _check(tmp_path, yaml.safe_dump(doc).encode())


def test_parse_counts_anchor_expansions_not_text_size():
    # 10 levels of 9 aliases: tiny text, 9**10 nodes when expanded
    lines = ["l0: &l0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, 10)]
    raw = "\n".join(lines).encode()
    assert len(raw) < 1000
    try:
        parse_yaml_bytes(raw)
    except Exception as e:  # noqa: BLE001 - the point is which exception
        assert "alias bomb" in str(e)
    else:
        raise AssertionError("alias bomb was expanded")
