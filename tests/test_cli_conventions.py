"""What a new user meets first: one error style and exit code per kind of mistake, help with
choices and examples, --version, completion, --stage by number or name everywhere."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from coher_kit import __version__
from coher_kit.cli import app

REPO = Path(__file__).resolve().parents[1]
PUSH = str(REPO / "curricula" / "push.yaml")
REACH = str(REPO / "curricula" / "reach_wall.yaml")
def _leaf_commands() -> list[str]:
    """Every command a user can run, from the app itself (a new command is checked without a list to update)."""
    import typer.main

    def walk(cmd, prefix):
        subs = getattr(cmd, "commands", None)
        if not subs:
            return [prefix]
        return [c for name, sub in sorted(subs.items()) for c in walk(sub, f"{prefix} {name}".strip())]

    return walk(typer.main.get_command(app), "")


COMMANDS = tuple(_leaf_commands())


def test_the_command_list_is_the_apps():
    for command in ("validate", "train", "evaluate", "sweep", "results collect", "config show", "fork",
                    "analyze stages", "analyze contacts", "curriculum generate"):
        assert command in COMMANDS


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "200"})


def error_line(r, code: int, command: str) -> str:
    assert r.exit_code == code and isinstance(r.exception, SystemExit), (r.exit_code, r.output)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"error: coher-kit {command}: "), lines[0]
    assert "Traceback" not in r.output
    return lines[0]


@pytest.mark.parametrize("args, option", [
    (["train", REACH, "--method", "ppo"], "--method"),
    (["train", REACH, "--device", "tpu"], "--device"),
    (["train", REACH, "--max-episodes", "-5"], "--max-episodes"),
    (["train", REACH, "--seed", "-1"], "--seed"),
    (["evaluate", REPO, "--policy", "worst"], "--policy"),
    (["evaluate", REPO, "--episodes", "0"], "--episodes"),
    (["sweep", REACH, "--seeds", "0-"], "--seeds"),
    (["sweep", REACH, "--methods", "coher,ppo"], "--methods"),
    (["validate", PUSH, "--format", "xml"], "--format"),
    (["compile", REACH, "--stage", "closed"], "--stage"),
    (["preview", REACH, "--stage", "7", "--png", "unused"], "--stage"),
    (["preview", REACH, "--port", "70000"], "--port"),
    (["export-franka", REACH, "--out", "unused", "--stage", "9"], "--stage"),
    (["export-franka", REACH, "--out", "unused", "--mount", "q=1"], "--mount"),
    (["import-franka", "layout.json", "--tolerance-mm", "-1"], "--tolerance-mm"),
    (["analyze", "contacts", REPO, "--window", "0"], "--window"),
    (["evaluate", REPO, "--start", "flying"], "--start"),
])
def test_a_bad_option_value_is_one_line_and_exit_code_2(args, option, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = invoke(*args)
    line = error_line(r, 2, " ".join(str(a) for a in args[:2]) if args[0] == "analyze" else args[0])
    assert f"'{option}'" in line
    assert not (tmp_path / "unused").exists() and not (tmp_path / "runs").exists()


def test_choices_are_named_in_the_refusal():
    line = error_line(invoke("train", REACH, "--method", "ppo"), 2, "train")
    assert "'ppo' is not one of 'coher', 'her', 'hgg', 'cher'" in line and "Value error" not in line


@pytest.mark.parametrize("args, command", [
    (["compile", "missing.yaml"], "compile"),
    (["preview", "missing.yaml", "--png", "x"], "preview"),
    (["export-franka", "missing.yaml", "--out", "x"], "export-franka"),
    (["import-franka", "missing.json"], "import-franka"),
    (["report", "missing_run"], "report"),
    (["train", "missing.yaml"], "train"),
    (["evaluate", "missing_run"], "evaluate"),
    (["analyze", "stages", "missing_run"], "analyze stages"),
    (["fork", "missing_run", "dest", "--checkpoint", "ckpt_000001000", "--set", "n_step=3"], "fork"),
    (["sweep", "missing.yaml"], "sweep"),
])
def test_an_invalid_file_is_exit_code_1_with_the_command_prefix(args, command, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    line = error_line(invoke(*args), 1, command)
    assert "missing" in line


def test_every_line_of_a_curriculum_error_has_the_prefix(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(Path(REACH).read_text().replace("delta: 0.8", "delta: 1.8").replace("episode_steps: 50", "episode_steps: -1"))
    line = error_line(invoke("compile", bad, "--out", tmp_path / "out"), 1, "compile")
    assert line.startswith(f"error: coher-kit compile: {bad}:10: episode_steps: ") and line.endswith("(and 1 more)")
    from coher_kit.cliutil import error_lines

    assert error_lines("a.yaml:1: x\na.yaml:2: y", "coher-kit compile") == (
        "error: coher-kit compile: a.yaml:1: x\nerror: coher-kit compile: a.yaml:2: y")


@pytest.mark.parametrize("command", COMMANDS)
def test_help_shows_choices_and_an_example_without_python_types(command):
    r = invoke(*command.split(), "--help")
    assert r.exit_code == 0, r.output
    assert "Examples:" in r.output and f"coher-kit {command}" in r.output.split("Examples:")[1]
    assert not re.search(r"<(bool|str|int|float|path|list\[[A-Za-z]+\]|int range)>", r.output), r.output


def test_help_shows_the_choices_of_an_option():
    assert "--method [coher|her|hgg|cher]" in invoke("train", "--help").output
    assert "--device [cpu|cuda]" in invoke("train", "--help").output
    assert "--policy [final|best|latest]" in invoke("evaluate", "--help").output
    assert "--format [text|json]" in invoke("validate", "--help").output
    assert "--stage N|NAME" in invoke("compile", "--help").output


def test_version_and_shell_completion():
    r = invoke("--version")
    assert r.exit_code == 0 and r.output == f"coher-kit {__version__}\n"
    r = invoke("--help")
    assert "--install-completion" in r.output and "--show-completion" in r.output and "Examples:" in r.output
    r = CliRunner().invoke(app, [], env={"_COHER_KIT_COMPLETE": "complete_bash", "COMP_WORDS": "coher-kit tra",
                                         "COMP_CWORD": "1"}, prog_name="coher-kit")
    assert "train" in r.output


def test_stage_by_name_in_compile_and_preview(tmp_path):
    r = invoke("compile", REACH, "--out", tmp_path, "--stage", "wall")
    assert r.exit_code == 0, r.output
    assert [p.parent.name for p in tmp_path.glob("reach_wall/stage_*/scene.xml")] == ["stage_1"]
    r = invoke("preview", REACH, "--stage", "wall", "--png", tmp_path / "png")
    assert r.exit_code == 0, r.output
    assert [p.name for p in (tmp_path / "png").iterdir()] == ["reach_wall_stage_1.png"]


def test_preview_policy_is_now_run_with_a_deprecation_notice(tmp_path):
    r = invoke("preview", REACH, "--run", tmp_path / "run")
    line = error_line(r, 1, "preview")
    assert line.startswith(f"error: coher-kit preview: --run {tmp_path / 'run'}: no policy_final.pt"), line
    r = invoke("preview", REACH, "--policy", tmp_path / "run")
    assert r.exit_code == 1
    notice, err = r.stderr.strip().splitlines()
    assert notice == "warning: coher-kit preview: --policy RUN is now --run RUN (evaluate's --policy picks final or best); the old name will go"
    assert err.startswith("error: coher-kit preview: --run ")
    assert "--policy" not in invoke("preview", "--help").output.replace("--policy is", "")
