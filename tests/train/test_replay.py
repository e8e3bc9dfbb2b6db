"""Replay buffer tests in the Stable-Baselines3 style (tests/test_her.py)."""

import numpy as np
import pytest

from coher_kit.train.replay import EMPTY_MESSAGE, EmptyReplayError, EpisodeReplay, scaled_threshold, trajectory_energy

T, OBS, GOAL, ACT = 5, 3, 2, 2


def reward_fn(achieved, desired, info):
    return -(np.linalg.norm(achieved - desired, axis=-1) > 0.05).astype(np.float32)


def episode(tag: float, n: int = 1):
    """Episodes whose every value encodes its tag (episode id) and time step."""
    t = np.arange(T + 1, dtype=np.float32)
    obs = np.stack([np.stack([np.full(T + 1, tag + k), t, t], -1) for k in range(n)]).astype(np.float32)
    ag = np.stack([np.stack([np.full(T + 1, tag + k), t], -1) for k in range(n)]).astype(np.float32)
    g = np.stack([np.stack([np.full(T, tag + k), np.full(T, -1.0)], -1) for k in range(n)]).astype(np.float32)
    act = np.zeros((n, T, ACT), np.float32)
    return obs, ag, g, act


def make(capacity=3, **kw):
    return EpisodeReplay(capacity, T, OBS, GOAL, ACT, reward_fn, **kw)


def test_sampling_before_an_episode_is_stored_raises_a_clear_error():
    buf = make()
    with pytest.raises(EmptyReplayError) as e:
        buf.sample(4, np.random.default_rng(0))
    assert str(e.value) == EMPTY_MESSAGE


def test_wrap_around_overwrites_the_oldest_episode():
    buf = make(capacity=3)
    for tag in (0, 10, 20, 30, 40):
        buf.add(*episode(tag))
    assert buf.size == 3 and buf.episodes_added == 5 and buf.steps_added == 5 * T
    # slots: 30 went to slot 0, 40 to slot 1, 20 stays in slot 2
    assert buf.obs[:, 0, 0].tolist() == [30, 40, 20]
    tags = buf.sample(500, np.random.default_rng(1)).o[:, 0]
    assert set(np.unique(tags)) == {20, 30, 40}


def test_adding_several_episodes_at_once_wraps_too():
    buf = make(capacity=3)
    buf.add(*episode(0, n=2))
    slots = buf.add(*episode(100, n=2))
    assert slots.tolist() == [2, 0]
    assert buf.obs[:, 0, 0].tolist() == [101, 1, 100]


def test_future_goals_stay_inside_their_episode_and_after_the_step():
    buf = make(capacity=4, her_ratio=1.0)
    for tag in (0, 10, 20, 30):
        buf.add(*episode(tag))
    b = buf.sample(2000, np.random.default_rng(2))
    assert np.all(b.g[:, 0] == b.o[:, 0])  # relabelled goal from the same episode
    t, future = b.o[:, 1], b.g[:, 1]
    assert np.all(future >= t + 1) and np.all(future <= T)
    assert set(np.unique(future - t)) >= {1.0}  # the very next step is a possible goal
    assert np.all(b.o2[:, 1] == t + 1)
    # the reward is recomputed for the relabelled goal: 0 exactly when the goal is the next step
    assert np.array_equal(b.r == 0, future == t + 1)


def test_her_ratio_zero_keeps_the_desired_goal_and_ratio_is_respected():
    buf = make(her_ratio=0.0)
    buf.add(*episode(0))
    b = buf.sample(100, np.random.default_rng(3))
    assert np.all(b.g[:, 1] == -1.0) and np.all(b.r == -1.0)
    buf = make(her_ratio=0.8)
    buf.add(*episode(0))
    b = buf.sample(20000, np.random.default_rng(4))
    assert abs(np.mean(b.g[:, 1] != -1.0) - 0.8) < 0.02


def test_wrong_episode_length_is_refused():
    buf = make()
    obs, ag, g, act = episode(0)
    with pytest.raises(ValueError, match="5 steps"):
        buf.add(obs[:, :-1], ag[:, :-1], g[:, :-1], act[:, :-1])


def test_trajectory_energy_matches_the_ebp_formula():
    dt = 0.04
    still = np.zeros((T + 1, 3))
    assert trajectory_energy(still, dt, 0.5) == 0.0
    # constant velocity v along x: E_1 = 0.5 v^2 (clipped), then no increase
    v = 0.2
    line = np.stack([np.arange(T + 1) * v * dt, np.zeros(T + 1), np.zeros(T + 1)], -1)
    assert trajectory_energy(line, dt, 0.5) == pytest.approx(0.5 * v**2)
    # lifting by 1 cm per step: potential m g dz per step (kinetic 0.5 (0.25)^2 = 0.03125 once)
    lift = np.stack([np.zeros(T + 1), np.zeros(T + 1), np.arange(T + 1) * 0.01], -1)
    expected = 0.5 * 0.25**2 + T * 9.81 * 0.01
    assert trajectory_energy(lift, dt, 0.5) == pytest.approx(expected)
    # clip per transition
    assert trajectory_energy(lift, dt, 0.05) == pytest.approx(T * 0.05)


def test_a_cube_pushed_2_cm_then_at_rest_keeps_the_energy_of_its_push():
    # pushed 1 cm in each of the first two steps (0.25 m/s), then at rest on the table (z = 0.42):
    # E = 0.5 (0.25)^2 = 0.03125 J/kg for two steps, then 0; dE = [0.03125, 0, -0.03125, 0, 0]:
    # the drop back to rest is clipped to 0, so the push's 0.03125 stays (unclipped it sums to 0)
    x = np.array([0.0, 0.01, 0.02, 0.02, 0.02, 0.02])
    push = np.stack([x, np.zeros(T + 1), np.full(T + 1, 0.42)], -1)
    assert trajectory_energy(push, 0.04, 0.5) == pytest.approx(0.03125)


def test_a_cube_that_drops_off_a_ledge_gets_no_energy():
    # falls 2 cm in step 3: E_3 = 9.81 (-0.02) + 0.5 (0.5)^2 = -0.0712, then -0.1962 at rest; every
    # dE is <= 0 and clipped to 0 (unclipped the energy would be negative and break the sampling)
    z = np.array([0.44, 0.44, 0.44, 0.42, 0.42, 0.42])
    drop = np.stack([np.zeros(T + 1), np.zeros(T + 1), z], -1)
    assert trajectory_energy(drop, 0.04, 0.5) == 0.0


def test_trajectory_energy_counts_height_from_the_start_and_scales_with_mass():
    # raised 1 cm once from z0 = 0.42 and held: dE_1 = 9.81 x 0.01 + 0.5 (0.25)^2, then
    # dE_2 = -0.03125 (the kinetic part goes) clipped to 0
    z = np.array([0.42, 0.43, 0.43, 0.43, 0.43, 0.43])
    lift = np.stack([np.zeros(T + 1), np.zeros(T + 1), z], -1)
    one = 9.81 * 0.01 + 0.5 * 0.25**2
    assert trajectory_energy(lift, 0.04, 0.5) == pytest.approx(one)
    assert trajectory_energy(lift, 0.04, 0.5, mass_kg=2.0) == pytest.approx(2 * one)


def test_trajectory_energy_of_a_batch_is_that_of_each_episode():
    rng = np.random.default_rng(0)
    ag = rng.uniform(0, 0.05, size=(4, T + 1, 3))
    batch = trajectory_energy(ag, 0.04, 0.5)
    assert batch.shape == (4,)
    assert np.allclose(batch, [trajectory_energy(a, 0.04, 0.5) for a in ag])


def test_the_buffer_defaults_are_the_papers():
    # her_ratio 0.8, energy clip 0.5 per transition and dt 0.04 s (Fetch's step), float32 storage
    buf = EpisodeReplay(2, T, OBS, GOAL, ACT, reward_fn, prioritization="energy")
    assert buf.her_ratio == 0.8 and (buf.energy_clip, buf.energy_dt_s) == (0.5, 0.04)
    assert [a.dtype for a in (buf.obs, buf.ag, buf.g, buf.actions)] == [np.float32] * 4
    assert buf.stage.dtype == np.int32 and buf.stage.tolist() == [-1, -1] and buf.current_stage == -1
    obs, ag, g, act = episode(0)
    ag[0] = np.stack([np.arange(T + 1) * 0.08, np.zeros(T + 1)], -1)  # 2 m/s from step 1 on
    buf.add(obs, ag, g, act)
    assert buf.energy[0] == pytest.approx(0.5, abs=1e-5)  # (float32 positions) E_1 = 0.5 (2)^2 = 2 J/kg clipped to 0.5, then dE = 0
    b = buf.sample(8, np.random.default_rng(0))
    assert b.r.dtype == np.float32 and b.o.dtype == np.float32


def test_an_unknown_prioritization_is_named():
    with pytest.raises(ValueError, match="unknown prioritization 'rank' \\(uniform or energy\\)"):
        make(prioritization="rank")


def test_energy_prioritisation_never_replays_still_episodes():
    buf = make(capacity=4, prioritization="energy", energy_dt_s=1.0)
    obs, ag, g, act = episode(0, n=2)
    ag[1, :, 1] = 0.0  # episode 1 never moves
    buf.add(obs, ag, g, act)
    assert buf.energy[1] == 0.0 and buf.energy[0] > 0
    b = buf.sample(300, np.random.default_rng(5))
    assert set(np.unique(b.episode)) == {0}


def test_energy_prioritisation_falls_back_to_uniform_when_nothing_moved():
    buf = make(capacity=4, prioritization="energy")
    obs, ag, g, act = episode(0, n=2)
    ag[:] = 0.0
    buf.add(obs, ag, g, act)
    b = buf.sample(300, np.random.default_rng(6))
    assert set(np.unique(b.episode)) == {0, 1}


def test_state_dict_round_trip_keeps_samples_identical():
    buf = make(capacity=3, prioritization="energy")
    for tag in (0, 10, 20, 30):
        buf.add(*episode(tag))
    other = make(capacity=3, prioritization="energy")
    other.load_state_dict(buf.state_dict())
    a, b = buf.sample(64, np.random.default_rng(7)), other.sample(64, np.random.default_rng(7))
    for k, (x, y) in zip(a._fields, zip(a, b)):
        assert np.array_equal(x, y), k
    assert (other.size, other.next, other.episodes_added) == (3, 1, 4)


def test_n_step_return_sums_the_discounted_rewards_and_stops_at_the_episode_end():
    gamma = 0.5
    buf = make(capacity=4, her_ratio=1.0, n_step=3, gamma=gamma)
    for tag in (0, 10, 20, 30):
        buf.add(*episode(tag))
    b = buf.sample(3000, np.random.default_rng(7))
    t, future = b.t, b.future
    k = np.minimum(3, T - t)
    assert set(np.unique(k)) == {1, 2, 3}  # samples near the end are cut short
    assert np.array_equal(b.steps, k)
    assert np.array_equal(b.o2[:, 1], t + k)  # the observation k steps on, same episode
    assert np.all(b.o2[:, 0] == b.o[:, 0])
    assert np.allclose(b.discount, gamma**k)
    # brute force: the reward of step t+i is 0 exactly when its achieved goal (index t+i+1) is the goal
    expected = np.array([sum(gamma**i * (0.0 if tt + i + 1 == ff else -1.0) for i in range(kk))
                         for tt, ff, kk in zip(t, future, k)])
    assert np.allclose(b.r, expected)
    assert np.any(b.r == -1.75) and np.any((b.r > -1.75) & (b.r < 0))  # whole and partial returns
    # the 1-step pair stays along (n_step_max): next observation and the first reward alone
    assert np.array_equal(b.o_next[:, 1], t + 1) and np.array_equal(b.r1, np.where(future == t + 1, 0.0, -1.0))


def test_n_step_one_is_the_one_step_sample_and_uses_the_same_random_draws():
    one, three = make(capacity=4, n_step=1), make(capacity=4, n_step=3)
    for tag in (0, 10, 20, 30):
        one.add(*episode(tag))
        three.add(*episode(tag))
    a, b = one.sample(64, np.random.default_rng(3)), three.sample(64, np.random.default_rng(3))
    assert np.all(a.discount == np.float32(0.98)) and np.all(a.steps == 1)  # gamma^1: the plain gamma
    assert a.r is a.r1 and a.o2 is a.o_next  # 1-step: the bootstrap pair is the next step's
    for key in ("o", "g", "a", "r1", "o_next", "episode", "t", "future", "her"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert np.array_equal(b.discount == np.float32(0.98), b.steps == 1)
    with pytest.raises(ValueError, match="n_step must be >= 1"):
        make(n_step=0)


def staged(capacity=20, stages=(0,) * 8 + (1,) * 2, **kw):
    """A buffer holding one episode per entry of `stages` (tag 10 * i), played on that stage."""
    buf = make(capacity=capacity, **kw)
    for i, s in enumerate(stages):
        buf.add(*episode(10 * i), stage=s)
    return buf


def test_current_share_zero_ignores_the_stage_tags_and_draws_as_before():
    tagged, plain = staged(), staged(stages=(0,) * 10)
    assert tagged.stage[:10].tolist() == [0] * 8 + [1] * 2 and tagged.current_stage == 1
    a, b = tagged.sample(256, np.random.default_rng(11)), plain.sample(256, np.random.default_rng(11))
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


@pytest.mark.parametrize("prioritization", ["uniform", "energy"])
def test_current_share_draws_that_share_from_the_current_stage(prioritization):
    # 2 of 10 episodes are on the current stage: a share of 0.5 gives 0.5 + 0.5 * 0.2 = 0.6 of the batch
    buf = staged(current_share=0.5, prioritization=prioritization, energy_dt_s=1.0)
    rng = np.random.default_rng(12)
    on_current = np.concatenate([buf.stage[buf.sample(256, rng).episode] == 1 for _ in range(40)])
    assert on_current.mean() == pytest.approx(0.6, abs=0.02)
    ep = buf.sample(256, rng).episode
    assert np.all(buf.stage[ep[:128]] == 1)  # round(0.5 * 256) from the current stage
    assert set(np.unique(ep)) == set(range(10))  # the rest from the whole buffer


def test_current_share_keeps_the_energy_prioritisation_inside_the_current_stage():
    buf = make(capacity=8, prioritization="energy", energy_dt_s=1.0, current_share=1.0)
    buf.add(*episode(0, n=4), stage=0)
    obs, ag, g, act = episode(100, n=2)
    ag[1, :, 1] = 0.0  # the second episode of the current stage never moves
    buf.add(obs, ag, g, act, stage=1)
    assert set(np.unique(buf.sample(300, np.random.default_rng(13)).episode)) == {4}


def test_current_share_uses_the_whole_buffer_when_one_stage_holds_everything():
    one, plain = staged(stages=(2,) * 6, current_share=0.5), staged(stages=(2,) * 6)
    a, b = one.sample(64, np.random.default_rng(14)), plain.sample(64, np.random.default_rng(14))
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_stage_tags_survive_the_state_dict_and_are_rebuilt_for_old_states():
    buf = make(capacity=4, current_share=0.5)
    for i, s in enumerate([0, 0, 1, 1, 2, 2]):  # wraps: slots hold episodes 4, 5, 2, 3
        buf.add(*episode(10 * i), stage=s)
    assert buf.episode_numbers().tolist() == [4, 5, 2, 3]
    other = make(capacity=4, current_share=0.5)
    other.load_state_dict(buf.state_dict())
    assert other.stage.tolist() == [2, 2, 1, 1] and other.current_stage == 2
    a, b = buf.sample(64, np.random.default_rng(15)), other.sample(64, np.random.default_rng(15))
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    old = {k: v for k, v in buf.state_dict().items() if k != "stage"}  # saved before the tags existed
    rebuilt = make(capacity=4)
    rebuilt.load_state_dict(old, stages=lambda numbers: numbers // 2)
    assert rebuilt.stage.tolist() == [2, 2, 1, 1] and rebuilt.current_stage == 2
    unknown = make(capacity=4)
    unknown.load_state_dict(old)
    assert unknown.stage.tolist() == [-1] * 4


def test_episode_numbers_before_the_ring_is_full():
    buf = staged(capacity=5, stages=(0, 0, 1))
    assert buf.episode_numbers().tolist() == [0, 1, 2, -1, -1]


def test_current_share_outside_zero_one_is_refused():
    with pytest.raises(ValueError, match="current_share"):
        make(current_share=1.5)


@pytest.mark.parametrize("scale, reached", [(1.0, [True, True, True, False]), (0.8, [True, True, False, False]),
                                            (0.5, [True, False, False, False])])
def test_a_threshold_scale_narrows_the_training_reward_to_that_fraction_of_the_radius(scale, reached):
    # distances 0.01, 0.035, 0.045, 0.06 in random directions around random goals; radius 0.05
    rng = np.random.default_rng(3)
    desired = rng.normal(size=(4, 3))
    direction = rng.normal(size=(4, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    achieved = desired + direction * np.array([0.01, 0.035, 0.045, 0.06])[:, None]
    r = scaled_threshold(reward_fn, scale)(achieved, desired, None)
    assert r.tolist() == [0.0 if ok else -1.0 for ok in reached]


def test_the_replay_relabels_with_the_scaled_reward():
    # achieved goals move 0.03 per step along one axis: with radius 0.05 the next step's goal counts as
    # reached; with scale 0.5 (radius 0.025) only the same position does
    t = np.arange(T + 1, dtype=np.float32)
    ag = np.stack([t * 0.03, np.zeros(T + 1)], -1)[None].astype(np.float32)
    obs = np.zeros((1, T + 1, OBS), np.float32)
    g = np.full((1, T, GOAL), 9.0, np.float32)
    act = np.zeros((1, T, ACT), np.float32)
    for scale in (1.0, 0.5):
        buf = EpisodeReplay(3, T, OBS, GOAL, ACT, scaled_threshold(reward_fn, scale), her_ratio=1.0)
        buf.add(obs, ag, g, act)
        b = buf.sample(2000, np.random.default_rng(0))
        gap = b.future - (b.t + 1)  # steps between the achieved goal after the step and the goal
        assert (b.r[gap == 0] == 0).all()
        assert (b.r[gap >= 2] == -1).all()
        assert (b.r[gap == 1] == (0.0 if scale == 1.0 else -1.0)).all() and (gap == 1).any()


def test_a_wrong_goal_or_action_length_alone_is_refused_with_the_shapes():
    obs, ag, g, act = episode(0)
    for bad in ((obs, ag, g[:, :-1], act), (obs, ag, g, act[:, :-1])):
        with pytest.raises(ValueError) as e:
            make().add(*bad)
        assert str(e.value).startswith("episodes must have 5 steps (obs 6); got obs (1, 6, 3)")


def test_episodes_stored_without_a_stage_are_on_stage_0_and_t_0_is_drawn():
    buf = make()
    buf.add(*episode(0))
    assert buf.stage.tolist() == [0, -1, -1]
    b = buf.sample(500, np.random.default_rng(0))
    assert set(np.unique(b.t)) == set(range(T))


def test_one_episode_on_the_current_stage_gets_its_share():
    buf = staged(stages=(0, 0, 0, 1), current_share=0.5)
    ep = buf.sample(64, np.random.default_rng(1)).episode
    assert np.all(ep[:32] == 3)


def test_the_batch_has_float32_returns_its_achieved_goals_and_one_info_per_transition():
    seen = []

    def reward64(achieved, desired, info):  # float64 and a column, as some reward functions give
        seen.append(info.shape == (len(achieved),) and all(i == {} for i in info))
        return reward_fn(achieved, desired, info).astype(np.float64)[:, None]

    for n_step in (1, 2):
        buf = EpisodeReplay(3, T, OBS, GOAL, ACT, reward64, n_step=n_step)
        buf.add(*episode(0))
        b = buf.sample(16, np.random.default_rng(0))
        assert b.r.shape == (16,) and b.r.dtype == np.float32
        assert np.array_equal(b.ag2, buf.ag[b.episode, b.t + 1])
    assert seen and all(seen)
    assert np.array_equal(b.steps, np.minimum(2, T - b.t))  # n_step 2 is not n_step 1


def test_an_n_step_longer_than_the_episode_returns_the_rest_of_it():
    gamma = 0.5
    buf = make(her_ratio=0.0, n_step=T + 3, gamma=gamma)  # desired goal never reached: r = -1 each step
    buf.add(*episode(0))
    b = buf.sample(200, np.random.default_rng(2))
    k = T - b.t
    assert np.array_equal(b.steps, k)
    assert np.allclose(b.r, -(1 - gamma**k) / (1 - gamma))  # every step to the end, none beyond


def test_the_state_dict_holds_the_filled_part_and_a_state_that_does_not_fit_is_named():
    buf = make(capacity=3)
    buf.add(*episode(0, n=2))
    state = buf.state_dict()
    assert state["obs"].shape == (2, T + 1, OBS) and state["counters"].tolist() == [2, 2, 2]
    small = make(capacity=1)
    with pytest.raises(ValueError) as e:
        small.load_state_dict(state)  # same shapes, two episodes for one slot
    assert str(e.value) == "replay state of shape (2, 6, 3) does not fit this buffer (1, 6, 3)"
    with pytest.raises(ValueError, match=r"replay state of shape \(2, 6, 3\) does not fit this buffer \(3, 6, 4\)"):
        EpisodeReplay(3, T, OBS + 1, GOAL, ACT, reward_fn).load_state_dict(state)


def test_an_old_state_of_one_episode_gets_its_stage_rebuilt():
    buf = make()
    buf.add(*episode(0))
    old = {k: v for k, v in buf.state_dict().items() if k != "stage"}
    rebuilt = make()
    rebuilt.load_state_dict(old, stages=lambda numbers: numbers + 4)
    assert rebuilt.stage.tolist() == [4, -1, -1]


def test_a_threshold_scale_above_one_widens_the_reward():
    desired = np.zeros((2, 2))
    achieved = np.array([[0.08, 0.0], [0.11, 0.0]])  # 1.6 and 2.2 times the radius 0.05
    assert scaled_threshold(reward_fn, 2.0)(achieved, desired, None).tolist() == [0.0, -1.0]
    assert scaled_threshold(reward_fn, 1.0) is reward_fn


def test_an_n_step_return_of_a_single_sample_runs_to_the_episode_end():
    # one sample: the live set shrinks to that one transition, which still sums every step
    buf = make(her_ratio=0.0, n_step=T + 3, gamma=0.5)
    buf.add(*episode(0))
    for seed in range(4):
        b = buf.sample(1, np.random.default_rng(seed))
        k = T - b.t
        assert np.allclose(b.r, -(1 - 0.5**k) / (1 - 0.5))


def test_a_scaled_reward_passes_the_infos_through():
    seen = []

    def fn(achieved, desired, info):
        seen.append(info)
        return reward_fn(achieved, desired, info)

    infos = np.array([{"a": 1}, {"a": 2}])
    scaled_threshold(fn, 0.5)(np.zeros((2, 2)), np.zeros((2, 2)), infos)
    assert seen[0] is infos


def test_a_sample_carries_the_action_taken_and_which_goals_were_relabelled():
    """Each transition's action is the one stored at its (episode, step); `her` marks the
    transitions whose goal is an achieved goal of the future (the others keep the desired one)."""
    buf = make(capacity=3, her_ratio=0.5)
    for tag in (0, 10, 20):
        obs, ag, g, _ = episode(tag)
        act = np.stack([np.full(T, tag), np.arange(T)], -1)[None].astype(np.float32)  # (tag, t)
        buf.add(obs, ag, g, act)
    s = buf.sample(400, np.random.default_rng(3))
    np.testing.assert_array_equal(s.a[:, 0], s.o[:, 0])  # the episode's tag
    np.testing.assert_array_equal(s.a[:, 1], s.t)
    assert s.her.dtype == bool and 0.4 < s.her.mean() < 0.6
    np.testing.assert_array_equal(s.g[s.her, 1], s.future[s.her])  # ag = (tag, step): the future step
    np.testing.assert_array_equal(s.g[~s.her, 1], -1.0)  # the desired goal's marker
