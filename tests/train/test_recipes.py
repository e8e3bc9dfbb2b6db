"""Recipes, runtime profiles and the config's sections: what a run is made of and what it records."""

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from coher_kit.cli import app
from coher_kit.train.api import compose_config, prepare_training
from coher_kit.train.config import SAME_NUMBERS_FIELDS, SECTIONS, ConfigError, TrainConfig, by_section, parse_sets, section_of
from coher_kit.train.recipes import DEFAULT_RECIPE, load_recipe, recipe_names
from coher_kit.train.runtime import NUMBER_FIELDS, PROFILES, RUNTIME_FIELDS, choose_profile
from coher_kit.sweep.sweep import RunSpec, train_command

ROOT = Path(__file__).resolve().parents[2]
CURRICULUM = ROOT / "curricula" / "reach_wall.yaml"
TINY = Path(__file__).parent / "fixtures" / "tiny.yaml"


def test_the_shipped_recipes_are_paper_and_fast_valid_and_free_of_runtime_fields():
    assert recipe_names() == ("fast", "paper") and DEFAULT_RECIPE == "fast"
    assert load_recipe("paper").values == {}  # the paper is every default
    fast = load_recipe("fast")
    assert fast.values == {"n_step": 3, "current_stage_share": 0.5, "reward_threshold_scale": 0.6,
                           "coher_hgg_stages": [0]}
    for name in recipe_names():
        r = load_recipe(name)
        assert r.summary and r.result and not set(r.values) & set(RUNTIME_FIELDS)
    with pytest.raises(ConfigError, match=r"--recipe: unknown recipe 'nope' \(choose fast or paper\)"):
        load_recipe("nope")
    assert set(fast.tasks) == {"pick_and_place"} and load_recipe("paper").tasks == {}
    assert fast.tasks["pick_and_place"]["config"] == {"demo_episodes": 100, "demo_stages": "each", "coher_hgg_stages": []}
    assert "pick_and_place_demos.md" in fast.tasks["pick_and_place"]["result"]


def test_a_recipe_has_values_of_its_own_for_a_task():
    pick, _, _, _ = compose_config("fast", "standard", task="pick_and_place")
    push, _, _, _ = compose_config("fast", "standard", task="push")
    assert pick.demo_episodes == 100 and pick.coher_hgg_stages == () and pick.n_step == 3
    assert push.demo_episodes == 0 and push.coher_hgg_stages == (0,)
    assert push == compose_config("fast", "standard")[0]  # no task: the recipe's own values
    # the file and the command line still win over the task's values
    over, _, _, _ = compose_config("fast", "standard", {"demo_episodes": 7}, task="pick_and_place")
    assert over.demo_episodes == 7
    assert compose_config("fast", "standard", task="pick_and_place", demo_episodes=0)[0].demo_episodes == 0
    assert compose_config("paper", "standard", task="pick_and_place")[0].demo_episodes == 0


def test_a_recipe_has_values_of_its_own_for_a_task_on_one_robot():
    """fast on the Panda's pick-and-place clones every demonstrated action (no Q-filter); on
    Fetch's, and on the Panda's push, the filter stays (the default)."""
    fast = load_recipe("fast")
    assert fast.tasks["pick_and_place"]["robots"]["panda"]["config"] == {"q_filter": False}
    assert "panda_pick_and_place.md" in fast.tasks["pick_and_place"]["robots"]["panda"]["result"]
    panda, _, _, _ = compose_config("fast", "standard", task="pick_and_place", robot="panda")
    fetch, _, _, _ = compose_config("fast", "standard", task="pick_and_place", robot="fetch")
    assert panda.q_filter is False and fetch.q_filter is True and TrainConfig().q_filter is True
    assert panda.demo_episodes == 100 and panda.n_step == 3  # the task's and the recipe's values stay
    assert panda.model_copy(update={"q_filter": True}) == fetch
    assert fetch == compose_config("fast", "standard", task="pick_and_place")[0]  # no robot: the task's values
    assert compose_config("fast", "standard", task="push", robot="panda")[0].q_filter is True
    assert compose_config("paper", "standard", task="pick_and_place", robot="panda")[0].q_filter is True
    # the command line still wins
    assert compose_config("fast", "standard", task="pick_and_place", robot="panda", q_filter=True)[0].q_filter is True


def test_train_and_config_show_take_the_robots_values_from_the_curriculum(tmp_path):
    r = CliRunner().invoke(app, ["config", "show", "--curriculum", str(ROOT / "curricula" / "panda_pick_and_place.yaml")])
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[0].startswith("# recipe fast for task pick_and_place on panda, runtime profile ")
    assert "  q_filter: false" in lines
    trainer = prepare_training(ROOT / "curricula" / "panda_pick_and_place.yaml", run_dir=tmp_path / "run",
                               config=TINY, runtime="one-core")
    trainer.close()
    assert trainer.cfg.q_filter is False and trainer.cfg.demo_episodes == 100
    assert yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())["q_filter"] is False


@pytest.mark.parametrize("tasks, message", [
    ({"stack": {"config": {"n_step": 2}}}, r"recipe odd: tasks: unknown task 'stack' \(known: push, pick_and_place, reach\)"),
    ({"push": {"config": {"num_envs": 2}}}, r"recipe odd \(task push\): sets runtime fields \(num_envs\)"),
    ({"push": {"config": {"n_step": 0}}}, r"recipe odd \(task push\).*n_step"),
    ({"push": {"robots": {"ur5": {"config": {"n_step": 2}}}}},
     r"recipe odd \(task push\): robots: unknown robot 'ur5' \(known: fetch, panda\)"),
    ({"push": {"robots": {"panda": {"config": {"torch_threads": 2}}}}},
     r"recipe odd \(task push, robot panda\): sets runtime fields \(torch_threads\)"),
    ({"push": {"config": {"demo_episodes": 5}, "robots": {"panda": {"config": {"demo_batch_size": 0}}}}},
     r"recipe odd \(task push, robot panda\).*demo_batch_size"),
    ({"push": {"robot": {"panda": {"config": {"n_step": 2}}}}},
     r"recipe odd \(task push\): unknown key 'robot' \(known: config, result, robots\)"),
    ({"push": {"robots": {"panda": {"confg": {"n_step": 2}}}}},
     r"recipe odd \(task push, robot panda\): unknown key 'confg' \(known: config, result\)"),
    ({"push": {"robots": {"panda": None}}}, r"recipe odd \(task push, robot panda\): must be a mapping with config, result$"),
    ({"push": {"robots": ["panda"]}}, r"recipe odd \(task push\): robots must be a mapping of robot names$"),
    ({"push": [1]}, r"recipe odd \(task push\): must be a mapping with config, result, robots$"),
])
def test_a_recipe_with_bad_task_values_is_refused(tmp_path, monkeypatch, tasks, message):
    import coher_kit.train.recipes as recipes

    (tmp_path / "odd.yaml").write_text(yaml.safe_dump({"summary": "s", "result": "r", "config": {}, "tasks": tasks}))
    monkeypatch.setattr(recipes.resources, "files", lambda _: tmp_path)
    with pytest.raises(ConfigError, match=message):
        load_recipe("odd")


def test_precedence_defaults_recipe_profile_file_command_line():
    cfg, name, profile, _ = compose_config("fast", "one-core", {"n_step": 5, "num_envs": 3}, "f.yaml",
                                           seed=4, reward_threshold_scale=0.8)
    assert (name, profile) == ("fast", "one-core")
    assert cfg.current_stage_share == 0.5  # the recipe's
    assert cfg.n_step == 5 and cfg.num_envs == 3  # the file's, over the recipe and the profile
    assert cfg.torch_threads == 1 and cfg.test_envs == 10  # the profile's
    assert cfg.reward_threshold_scale == 0.8 and cfg.seed == 4  # the command line's, over everything
    assert cfg.batch_size == TrainConfig().batch_size  # a default
    paper, name, _, _ = compose_config("paper", "standard")
    assert paper.cpu_linear == "auto"  # the profile's: a run probes the kernels when it starts
    assert paper.model_copy(update={"cpu_linear": "blas"}) == TrainConfig() and name == "paper"
    assert compose_config()[1] == DEFAULT_RECIPE


def test_her_with_the_fast_recipe_is_the_same_learner_without_hgg_goals():
    from coher_kit.train.config import hgg_goal_stages

    her, _, _, _ = compose_config("fast", "standard", method="her")
    coher, _, _, _ = compose_config("fast", "standard", method="coher")
    assert hgg_goal_stages(her) == () and hgg_goal_stages(coher) == (0,)
    assert {k: v for k, v in her if k != "method"} == {k: v for k, v in coher if k != "method"}


def test_a_profile_is_chosen_from_the_cores_each_run_has():
    assert choose_profile(cores=2, runs=2) == "one-core" and choose_profile(cores=1) == "one-core"
    assert choose_profile(cores=2, runs=1) == "standard" and choose_profile(cores=16, runs=4) == "standard"
    # one-core: the settings of the former benchmarks/configs/sweep_one_core.yaml
    assert PROFILES["one-core"].values == {"num_envs": 1, "torch_threads": 1, "parallel_grads": False, "test_envs": 10,
                                           "cpu_linear": "auto"}
    assert PROFILES["standard"].values == {"cpu_linear": "auto"}
    assert {section_of(k) for k in RUNTIME_FIELDS} == {"runtime"} and set(NUMBER_FIELDS) <= set(RUNTIME_FIELDS)
    # the others are the ones tested to give the same numbers (torch_threads: not tested either way)
    assert set(RUNTIME_FIELDS) - set(NUMBER_FIELDS) - {"torch_threads"} <= set(SAME_NUMBERS_FIELDS)


def test_a_sweep_gives_new_runs_its_profile_and_resumed_ones_none():
    spec, run = RunSpec("coher", 0), Path("r")
    new = train_command(CURRICULUM, spec, run, False, ["--recipe", "paper"], "one-core")
    again = train_command(CURRICULUM, spec, run, True, ["--recipe", "paper"], "one-core")
    assert new[-2:] == ["--runtime", "one-core"] and "--recipe" in new
    assert "--runtime" not in again and again[-1] == "--resume" and "--recipe" in again


def test_every_field_has_a_section_and_a_short_description():
    for name, field in TrainConfig.model_fields.items():
        assert section_of(name) in SECTIONS, name
        assert field.description and len(field.description) <= 300, name
    grouped = by_section(TrainConfig().model_dump())
    assert list(grouped) == list(SECTIONS)
    assert sum(map(len, grouped.values())) == len(TrainConfig.model_fields)


def test_set_values_are_read_as_yaml():
    assert parse_sets(["n_step=3", "coher_hgg_stages=[0, 1]", "n_step_max=true", "noise_color=1.0"]) == {
        "n_step": 3, "coher_hgg_stages": [0, 1], "n_step_max": True, "noise_color": 1.0}
    with pytest.raises(ConfigError, match="--set n_step: expected KEY=VALUE"):
        parse_sets(["n_step"])


def test_the_run_directory_records_the_recipe_and_the_runtime(tmp_path):
    run = tmp_path / "run"
    trainer = prepare_training(CURRICULUM, run_dir=run, config=TINY, recipe="paper", runtime="one-core",
                               sets={"num_envs": 1})
    trainer.close()
    assert json.loads((run / "run.json").read_text())["recipe"] == "paper"
    rt = json.loads((run / "runtime.json").read_text())
    assert rt["profile"] == "one-core" and rt["chosen"] == "--runtime"
    assert rt["values"]["num_envs"] == 1 and rt["values"]["torch_threads"] == 1  # tiny.yaml, then --set
    assert set(rt["changes_numbers"]) == set(NUMBER_FIELDS)
    stored = yaml.safe_load((run / "config.yaml").read_text())
    assert stored["n_step"] == 1 and stored["test_envs"] == 10


def test_a_resume_keeps_the_recorded_config_and_refuses_another_recipe(tmp_path):
    run = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", str(CURRICULUM), "--config", str(TINY), "--recipe", "paper", "--run-dir",
                                 str(run), "--max-episodes", "2", "--no-progress"])
    assert r.exit_code == 0, r.output
    # no --recipe: the recorded one (paper), not the default fast
    trainer = prepare_training(CURRICULUM, run_dir=run, resume=True, max_episodes=4)
    try:
        assert trainer.cfg.n_step == 1 and trainer.cfg.coher_hgg_stages == () and trainer.goals is None
        assert trainer.cfg.num_envs == 2  # the recorded runtime, not a new automatic profile
    finally:
        trainer.close()
    r = CliRunner().invoke(app, ["train", str(CURRICULUM), "--recipe", "fast", "--run-dir", str(run), "--resume",
                                 "--no-progress"])
    assert r.exit_code == 1
    assert r.stderr.strip() == (f"error: coher-kit train: --recipe fast: the run in {run} was started with recipe paper; resume it "
                                "with --recipe paper or without --recipe")


def test_recipes_and_config_show_commands():
    r = CliRunner().invoke(app, ["recipes"])
    assert r.exit_code == 0
    lines = r.stdout.splitlines()
    assert lines[0].startswith("fast (default): ") and any(line.startswith("paper: ") for line in lines)
    assert sum("measured: push" in line for line in lines) == 2
    assert "  on pick_and_place also sets: demo_episodes=100, demo_stages=each, coher_hgg_stages=[]" in lines
    robot = lines.index("  on pick_and_place with panda also sets: q_filter=False")
    assert lines[robot + 1].startswith("    measured: panda_pick_and_place, coher, seed 10 forked")
    pick = ROOT / "curricula" / "pick_and_place.yaml"
    r = CliRunner().invoke(app, ["config", "show", "--runtime", "one-core", "--curriculum", str(pick)])
    assert r.exit_code == 0, r.output
    assert r.stdout.splitlines()[0] == "# recipe fast for task pick_and_place on fetch, runtime profile one-core (--runtime)"
    assert "  demo_episodes: 100" in r.stdout.splitlines() and "  coher_hgg_stages: []" in r.stdout.splitlines()
    r = CliRunner().invoke(app, ["config", "show", "--curriculum", str(ROOT / "nope.yaml")])
    assert r.exit_code == 1 and "nope.yaml" in r.stderr and r.stderr.count("\n") == 1
    r = CliRunner().invoke(app, ["config", "show", "--recipe", "paper", "--runtime", "one-core", "--set", "n_step=2"])
    assert r.exit_code == 0, r.output
    out = r.stdout.splitlines()
    assert out[0] == "# recipe paper, runtime profile one-core (--runtime)"
    heads = [line.split(":")[0] for line in out if line and not line.startswith((" ", "#"))]
    assert heads == list(SECTIONS)
    assert "  n_step: 2" in out and "  num_envs: 1" in out
    for bad in (["--recipe", "nope"], ["--runtime", "many"], ["--set", "n_step"]):
        r = CliRunner().invoke(app, ["config", "show", *bad])
        assert r.exit_code == 2 and r.stderr.count("\n") == 1, (bad, r.output)
        assert r.stderr.startswith(f"error: coher-kit config show: Invalid value for '{bad[0]}': "), r.stderr
