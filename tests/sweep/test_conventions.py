"""sweep and report as a new user meets them: a Ray address with no cluster is one line before
anything is written; one seed given twice counts once."""

from __future__ import annotations

import json
import shutil
import socket
import threading
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.sweep.report import build_report
from coher_kit.sweep.runs import RunReadError
from tests.sweep.fixtures import make_run

REPO = Path(__file__).resolve().parents[2]
REACH = REPO / "curricula" / "reach_wall.yaml"


@pytest.fixture
def not_ray():
    """A server that accepts connections and answers like no Ray service does."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    stop = threading.Event()

    def serve():
        srv.settimeout(0.2)
        while not stop.is_set():
            try:
                c, _ = srv.accept()
            except OSError:
                continue
            c.sendall(b"HTTP/1.0 400 Bad Request\r\n\r\n")
            c.close()

    t = threading.Thread(target=serve, daemon=True)
    t.start()
    yield f"127.0.0.1:{srv.getsockname()[1]}"
    stop.set()
    t.join()
    srv.close()


@pytest.mark.parametrize("which", ["auto", "not_ray"])
def test_a_ray_address_without_a_cluster_is_refused_before_anything_is_written(which, tmp_path, monkeypatch, request):
    pytest.importorskip("ray")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path / "raytmp"))  # no session file of an earlier cluster
    address = "auto" if which == "auto" else request.getfixturevalue("not_ray")
    out = tmp_path / "sweep"
    r = CliRunner().invoke(app, ["sweep", str(REACH), "--out", str(out), "--ray-address", address, "--seeds", "0"])
    assert r.exit_code == 1, r.output
    assert r.stdout == ""  # no "sweep: 0/1 done" before the refusal
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: coher-kit sweep: --ray-address {address}: no Ray cluster"), r.stderr
    assert "Traceback" not in r.output and not out.exists()


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # nothing listens once the socket is closed


@pytest.mark.parametrize("where", ["session_file", "env"])
def test_ray_auto_pointing_at_a_dead_cluster_is_refused_at_once(where, tmp_path, monkeypatch):
    """A cluster that died leaves its address in ray_current_cluster; ray.init('auto') then waits on it
    for minutes. The sweep probes the address Ray's lookup finds and refuses in one line."""
    pytest.importorskip("ray")
    dead = f"127.0.0.1:{_closed_port()}"
    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path / "raytmp"))
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    if where == "env":
        monkeypatch.setenv("RAY_ADDRESS", dead)
    else:
        (tmp_path / "raytmp" / "ray").mkdir(parents=True)
        (tmp_path / "raytmp" / "ray" / "ray_current_cluster").write_text(dead + "\n")
    out = tmp_path / "sweep"
    t0 = time.monotonic()
    r = CliRunner().invoke(app, ["sweep", str(REACH), "--out", str(out), "--ray-address", "auto", "--seeds", "0"])
    assert r.exit_code == 1, r.output
    assert time.monotonic() - t0 < 30  # ray.init would retry for minutes
    line = r.stderr.strip()
    assert line == (f"error: coher-kit sweep: --ray-address auto: no Ray cluster answers at {dead}, the address "
                    "Ray found for it (Connection refused)"), r.stderr
    assert not out.exists()


def test_one_seed_given_twice_counts_once_with_a_warning(tmp_path):
    a = make_run(tmp_path / "a", "coher", 0, [200, 400, 600, 900])
    b = tmp_path / "copy_of_a"
    shutil.copytree(a, b)
    make_run(tmp_path / "c", "coher", 1, [200, 400, 600, 1100])
    doc = build_report([a, b, tmp_path / "c"], tmp_path / "report")
    row = doc["table1"][0]
    assert (row["runs"], row["solved"]) == (2, 2)
    assert doc["warnings"] == [f"{b} is a copy of {a} (coher seed 0 of 'push'): counted once"]
    r = CliRunner().invoke(app, ["report", str(a), str(b), "--out", str(tmp_path / "r2")])
    assert r.exit_code == 0, r.output
    assert f"warning: coher-kit report: {b} is a copy of {a}" in r.stderr and "coher: 1/1 solved" in r.stdout


def test_one_seed_twice_with_different_results_is_refused(tmp_path):
    a = make_run(tmp_path / "a", "coher", 0, [200, 400, 600, 900])
    b = make_run(tmp_path / "b", "coher", 0, [200, 400, 600, 1200])
    with pytest.raises(RunReadError, match=rf"{a} and {b} are both coher seed 0 of 'push' but disagree"):
        build_report([a, b], tmp_path / "report")
    r = CliRunner().invoke(app, ["report", str(a), str(b), "--out", str(tmp_path / "r")])
    assert r.exit_code == 1 and r.stderr.startswith("error: coher-kit report: ") and r.stderr.count("\n") == 1


def test_the_stage_figure_names_stages_from_0(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from coher_kit.sweep import report

    a = make_run(tmp_path / "a", "coher", 0, [200, 400, 600, 900])
    names = ["open_table", "high_wall", "low_wall", "narrow_gap"]
    (a / "stages.json").write_text(json.dumps([{"index": i, "name": n, "delta": 0.9} for i, n in enumerate(names)]))
    seen = {}
    real = report._save

    def spy(fig, out, stem):
        if stem == "fig_stages":
            seen["ticks"] = [t.get_text() for t in fig.axes[0].get_xticklabels()]
        return real(fig, out, stem)

    report._save = spy
    try:
        build_report([a], tmp_path / "report")
    finally:
        report._save = real
    assert seen["ticks"] == [f"stage {i}\n{n}" for i, n in enumerate(names)]
