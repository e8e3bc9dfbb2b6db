import copy
import math
import warnings

import numpy as np
import pytest
import torch

from coher_kit.train.config import TrainConfig
from coher_kit.train.ddpg import DDPGAgent, DivergedError
from coher_kit.train.replay import ReplaySamples
from coher_kit.train.runtime.kernels import onednn_available
from coher_kit.train.normalizer import RunningNormalizer


def test_normalizer_statistics_clip_and_min_std():
    rng = np.random.default_rng(0)
    x = rng.normal([1.0, -2.0, 5.0], [2.0, 0.5, 0.0], size=(5000, 3))
    n = RunningNormalizer(3, eps=1e-2, clip=5.0)
    assert np.array_equal(n.normalize(np.ones(3)), np.ones(3, np.float32))  # identity before data
    n.update(x[:2000])
    n.update(x[2000:])
    assert np.allclose(n.mean, x.mean(0), atol=1e-5)
    assert np.allclose(n.std[:2], x.std(0)[:2], rtol=1e-4)
    assert n.std[2] == pytest.approx(1e-2)  # constant input: std floor
    assert n.normalize(np.array([1.0, -2.0, 6.0]))[2] == 5.0  # (6 - 5) / 0.01 clipped
    m = RunningNormalizer(3)
    m.load_state_dict(n.state_dict())
    assert np.array_equal(m.mean, n.mean) and np.array_equal(m.std, n.std)


def small_cfg(**kw):
    return TrainConfig(hidden_sizes=(16, 16), batch_size=8, **kw)


def batch(rng, n=8, r=-1.0, gamma=0.98):
    """A 1-step batch of n transitions (the fields the agent reads, the rest placeholders)."""
    o2 = rng.normal(size=(n, 3)).astype(np.float32)
    rew = np.full(n, r, np.float32)
    idx = np.zeros(n, np.int64)
    return ReplaySamples(o=rng.normal(size=(n, 3)).astype(np.float32), g=rng.normal(size=(n, 2)).astype(np.float32),
                         a=rng.uniform(-1, 1, (n, 2)).astype(np.float32), r=rew, o2=o2,
                         discount=np.full(n, gamma, np.float32), steps=np.ones(n, np.int64), r1=rew, o_next=o2,
                         ag2=np.zeros((n, 2), np.float32), episode=idx, t=idx, future=idx + 1, her=idx > 0)


def test_critic_target_is_clipped_to_the_return_range():
    torch.manual_seed(0)
    agent = DDPGAgent(3, 2, 2, small_cfg(gamma=0.9), torch.device("cpu"))
    with torch.no_grad():  # a target critic that says +100 everywhere, then -100 everywhere
        agent.critic_target.net[-1].bias.fill_(100.0)
        agent.critic_target.net[-1].weight.zero_()
    rng = np.random.default_rng(0)
    b = batch(rng, r=-1.0, gamma=0.9)
    x = agent._input(b.o, b.g)
    q = agent.critic(x, torch.as_tensor(b.a)).detach()
    stats = agent.update(b)
    assert stats["critic_loss"] == pytest.approx(torch.mean((q - (-1.0 + 0.9 * 0.0)) ** 2).item(), rel=1e-5)
    with torch.no_grad():
        agent.critic_target.net[-1].bias.fill_(-100.0)
    q = agent.critic(x, torch.as_tensor(b.a)).detach()
    stats = agent.update(b)
    assert stats["critic_loss"] == pytest.approx(torch.mean((q - (-1.0 + 0.9 * -10.0)) ** 2).item(), rel=1e-5)


def test_actor_loss_has_the_action_l2_term():
    torch.manual_seed(0)
    agent = DDPGAgent(3, 2, 2, small_cfg(action_l2=2.0), torch.device("cpu"))
    b = batch(np.random.default_rng(1))
    x = agent._input(b.o, b.g)
    with torch.no_grad():
        pi = agent.actor(x)
        expected = (-agent.critic(x, pi).mean() + 2.0 * (pi**2).mean()).item()
    assert agent.update(b)["actor_loss"] == pytest.approx(expected, rel=1e-5)


def test_polyak_moves_targets_by_one_minus_polyak():
    torch.manual_seed(0)
    agent = DDPGAgent(3, 2, 2, small_cfg(polyak=0.95), torch.device("cpu"))
    before = [p.clone() for p in agent.critic_target.parameters()]
    agent.update(batch(np.random.default_rng(2)))
    main = [p.clone() for p in agent.critic.parameters()]
    agent.update_targets()
    for b0, m, t in zip(before, main, agent.critic_target.parameters()):
        assert torch.allclose(t, 0.95 * b0 + 0.05 * m, atol=1e-7)


def test_actor_gradient_does_not_change_the_critic_through_the_actor_loss():
    torch.manual_seed(0)
    cfg = small_cfg(critic_lr=1e-12)  # critic practically frozen: only the actor may move
    agent = DDPGAgent(3, 2, 2, cfg, torch.device("cpu"))
    before = [p.clone() for p in agent.critic.parameters()]
    actor_before = [p.clone() for p in agent.actor.parameters()]
    agent.update(batch(np.random.default_rng(3)))
    assert all(torch.allclose(a, b, atol=1e-9) for a, b in zip(before, agent.critic.parameters()))
    assert any(not torch.equal(a, b) for a, b in zip(actor_before, agent.actor.parameters()))


def test_exploration_random_actions_with_probability_eps_and_gaussian_noise():
    o, g = np.zeros((4000, 3), np.float32), np.zeros((4000, 2), np.float32)
    torch.manual_seed(0)
    agent = DDPGAgent(3, 2, 2, small_cfg(random_eps=0.3, noise_std=0.0), torch.device("cpu"))
    greedy = agent.act(o, g)
    assert np.allclose(greedy, greedy[0]) and np.all(np.abs(greedy) < 1)
    a = agent.act(o, g, np.random.default_rng(4), explore=True)
    assert np.all(np.abs(a) <= 1.0)
    assert abs(np.mean(np.any(a != greedy, axis=1)) - 0.3) < 0.03
    agent = DDPGAgent(3, 2, 2, small_cfg(random_eps=0.0, noise_std=0.2), torch.device("cpu"))
    greedy = agent.act(o, g)
    a = agent.act(o, g, np.random.default_rng(5), explore=True)
    assert abs(np.std(a - greedy) - 0.2) < 0.01 and np.all(np.abs(a) <= 1.0)
    r = agent.act(o, g, np.random.default_rng(6), random_only=True)
    assert abs(r.mean()) < 0.05 and r.min() >= -1 and r.max() <= 1 and r.std() > 0.5


def test_nan_loss_stops_with_a_clear_error():
    agent = DDPGAgent(3, 2, 2, small_cfg(), torch.device("cpu"))
    b = batch(np.random.default_rng(5))
    b.r[:] = math.nan
    with pytest.raises(DivergedError, match="critic_loss is not finite at update 1"):
        agent.update(b)


def _trained(cfg, steps=5, parallel=lambda i: None):
    torch.manual_seed(0)
    agent = DDPGAgent(3, 2, 2, cfg, torch.device("cpu"))
    rng = np.random.default_rng(2)
    try:
        stats = [agent.update(batch(rng, n=64), parallel=parallel(i)) for i in range(steps)]
    finally:
        agent.close()
    return agent, stats


def test_parallel_gradients_give_the_same_update_as_sequential_ones():
    par, s_par = _trained(TrainConfig(hidden_sizes=(64, 64), parallel_grads=True))
    seq, s_seq = _trained(TrainConfig(hidden_sizes=(64, 64), parallel_grads=False))
    # grads_yield switches update by update (one thread while the collector plays): same numbers
    mixed, s_mixed = _trained(TrainConfig(hidden_sizes=(64, 64), parallel_grads=True), parallel=lambda i: i % 2 == 0)
    assert s_par == s_seq == s_mixed
    for net in ("actor", "critic"):
        for p, q, r in zip(*(getattr(a, net).parameters() for a in (par, seq, mixed))):
            assert torch.equal(p, q) and torch.equal(p, r)
    assert par._grad_pool is None and mixed._grad_pool is None  # closed


def test_bf16_update_stays_close_to_fp32_and_restores_the_matmul_setting():
    from coher_kit.train.runtime.kernels import BF16_INACTIVE_MESSAGE, cpu_bf16_matmul_active
    from coher_kit.train.networks import network_widths

    before = torch.backends.mkldnn.matmul.fp32_precision
    # the products of _trained's networks (3 + 2 inputs, 2 actions) at its batch size (64): oneDNN
    # picks bfloat16 by shape, so a probe of other sizes would not tell
    active = cpu_bf16_matmul_active(network_widths(5, 2, (64, 64)), 64)
    assert torch.backends.mkldnn.matmul.fp32_precision == before
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lo, s_lo = _trained(TrainConfig(hidden_sizes=(64, 64), batch_size=64, precision="bf16"), steps=1)
    hi, s_hi = _trained(TrainConfig(hidden_sizes=(64, 64), batch_size=64), steps=1)
    assert torch.backends.mkldnn.matmul.fp32_precision == before
    for k in ("critic_loss", "actor_loss", "q_mean"):
        assert s_lo[0][k] == pytest.approx(s_hi[0][k], rel=0.05, abs=1e-3)
    said = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    # the losses come from the forward products, the updated weights from the backward ones too
    weights_equal = all(torch.equal(p, q) for net in ("actor", "critic")
                        for p, q in zip(getattr(lo, net).parameters(), getattr(hi, net).parameters()))
    if active:  # the products really ran in bfloat16
        assert (s_lo != s_hi or not weights_equal) and BF16_INACTIVE_MESSAGE not in said
    else:  # a CPU without bfloat16 instructions (or kernels for these sizes): fp32, and the user is told
        # fp32 to the last bits where the products stay on the default path; where the bf16 setting
        # sends them to oneDNN's fp32 kernels (an AMD EPYC with avx512_bf16), other last bits
        for k in ("critic_loss", "actor_loss", "q_mean"):
            assert s_lo[0][k] == pytest.approx(s_hi[0][k], rel=1e-5, abs=1e-7)
        for net in ("actor", "critic"):
            for p, q in zip(getattr(lo, net).parameters(), getattr(hi, net).parameters()):
                torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-7)
        assert said.count(BF16_INACTIVE_MESSAGE) == 1


def test_the_bf16_probe_tells_bfloat16_from_fp32_by_the_error_not_the_bits():
    from coher_kit.train.runtime.kernels import BF16_REL_ERROR, _rel_error

    g = torch.Generator().manual_seed(3)
    x, w = torch.randn(256, 256, generator=g), torch.randn(256, 256, generator=g)
    exact = x.double() @ w.double().T
    fp32 = x @ w.T
    bf16 = (x.bfloat16() @ w.bfloat16().T).float()  # bfloat16 inputs, as oneDNN's bf16 kernels take them
    assert _rel_error(fp32, exact) < BF16_REL_ERROR / 10
    assert _rel_error(bf16, exact) > BF16_REL_ERROR * 3


def test_in_place_relu_networks_match_plain_sequential_bit_for_bit():
    """The MLP's in-place ReLUs and F.linear calls give the same outputs and gradients as
    nn.Sequential with nn.ReLU, and the same state-dict keys (checkpoints of either load into the other)."""
    from coher_kit.train.networks import Critic

    torch.manual_seed(0)
    critic = Critic(5, 2, (32, 32, 32))
    plain = torch.nn.Sequential(*critic.net)  # the same layer objects, stock forward
    assert list(plain.state_dict()) == list(critic.net.state_dict())
    x, a = torch.randn(64, 5), torch.randn(64, 2, requires_grad=True)
    q = critic(x, a)
    q_plain = plain(torch.cat([x, a], -1))
    assert torch.equal(q, q_plain)
    params = [a, *critic.parameters()]
    g = torch.autograd.grad(q.square().mean(), params)
    g_plain = torch.autograd.grad(q_plain.square().mean(), params)
    assert all(torch.equal(u, v) for u, v in zip(g, g_plain))
    inp = torch.randn(64, 7)
    before = inp.clone()
    assert torch.equal(critic.net(inp), plain(inp))
    assert torch.equal(inp, before)  # the network's input itself is not rectified in place
    from coher_kit.train.networks import Actor

    actor = Actor(5, 2, (32, 32, 32))  # ends in a tanh layer
    with torch.no_grad():
        assert torch.equal(actor(x), torch.nn.Sequential(*actor.net)(x))


def test_the_batch_discount_multiplies_the_target_q_bit_for_bit_as_gamma_did():
    """Every batch carries gamma^k per sample (k = 1 for 1-step targets): a discount of gamma
    gives exactly the numbers of r + gamma Q' (the float32 product of the scalar), and a discount
    of 0 makes the target the reward alone (the critic then regresses to r)."""
    def run(discount):
        torch.manual_seed(0)
        agent = DDPGAgent(3, 2, 2, small_cfg(gamma=0.9, parallel_grads=False), torch.device("cpu"))
        b = batch(np.random.default_rng(8), r=-0.5)._replace(discount=np.full(8, discount, np.float32))
        stats = [agent.update(b) for _ in range(200)]
        with torch.no_grad():
            q = agent.critic(agent._input(b.o, b.g), torch.as_tensor(b.a))
        return stats, q

    s_one, q_one = run(0.9)
    torch.manual_seed(0)
    q_next = torch.randn(64, 1) * 10
    r = -torch.rand(64, 1)
    assert torch.equal(r + 0.9 * q_next, r + torch.full((64, 1), 0.9) * q_next)
    _, q_zero = run(0.0)
    assert torch.allclose(q_zero, torch.full_like(q_zero, -0.5), atol=0.05)  # y = r
    assert not torch.allclose(q_one, torch.full_like(q_one, -0.5), atol=0.05)  # y = r + 0.9 Q' drifts lower


def test_n_step_max_takes_the_larger_of_the_n_step_and_the_one_step_target():
    torch.manual_seed(0)
    agent = DDPGAgent(3, 2, 2, small_cfg(gamma=0.9, n_step=3, n_step_max=True), torch.device("cpu"))
    rng = np.random.default_rng(9)
    x2, x2_1 = (torch.as_tensor(rng.normal(size=(16, 5)).astype(np.float32)) for _ in range(2))
    r = torch.as_tensor(rng.uniform(-2.7, 0, (16, 1)).astype(np.float32))  # 3-step returns
    r1 = torch.as_tensor(-(rng.random((16, 1)) < 0.5).astype(np.float32))  # 1-step rewards
    disc = torch.full((16, 1), 0.9**3)
    y_n, y_1 = agent._target(x2, r, disc), agent._target(x2_1, r1, torch.full((16, 1), 0.9))
    y = agent._target(x2, r, disc, (x2_1, r1))
    assert torch.allclose(y, torch.maximum(y_n, y_1), atol=1e-6)
    assert (y_n > y_1).any() and (y_1 > y_n).any()  # both sides win somewhere: the max is not one of them
    # through update(): the agent builds the 1-step pair from the batch's r1 / o_next only when asked
    b = batch(rng)._replace(discount=np.full(8, 0.9**3, np.float32), r1=np.zeros(8, np.float32),
                            o_next=rng.normal(size=(8, 3)).astype(np.float32))
    seen = []
    agent._target = lambda *args: seen.append(args[3]) or DDPGAgent._target(agent, *args)
    agent.update(b)
    assert seen[0] is not None and torch.equal(seen[0][1], torch.zeros(8, 1))
    plain = DDPGAgent(3, 2, 2, small_cfg(gamma=0.9, n_step=3), torch.device("cpu"))
    plain._target = lambda *args: seen.append(args[3]) or DDPGAgent._target(plain, *args)
    plain.update(b)
    assert seen[1] is None


def _adam_pair(seed=0):
    torch.manual_seed(seed)
    nets = [torch.nn.Sequential(torch.nn.Linear(5, 7), torch.nn.ReLU(), torch.nn.Linear(7, 2)) for _ in range(2)]
    nets[1].load_state_dict(nets[0].state_dict())
    return nets, [torch.optim.Adam(n.parameters(), lr=3e-3, fused=True) for n in nets]


def _grads(net, x):
    for p, g in zip(net.parameters(), torch.autograd.grad(net(x).pow(2).mean(), list(net.parameters()))):
        p.grad = g


def test_fused_adam_step_matches_the_optimiser_bit_for_bit_and_skips_its_step():
    from coher_kit.train.runtime.kernels import FusedAdamStep

    (ref, net), (ref_opt, opt) = _adam_pair()
    fast = FusedAdamStep(opt)
    calls = []
    real_step = opt.step
    opt.step = lambda *a, **k: (calls.append(1), real_step(*a, **k))
    xs = torch.randn(6, 4, 5, generator=torch.Generator().manual_seed(1))
    for x in xs:
        for n in (ref, net):
            _grads(n, x)
        ref_opt.step()
        fast.step()
    assert len(calls) == 1  # only the first step (it creates the state) went through opt.step
    for a, b in zip(ref.parameters(), net.parameters()):
        assert torch.equal(a, b)
    for a, b in zip(ref_opt.state.values(), opt.state.values()):
        assert all(torch.equal(a[k], b[k]) for k in ("exp_avg", "exp_avg_sq", "step"))
    assert float(next(iter(opt.state.values()))["step"]) == 6

    # a loaded state brings new tensors: the steps after it move those (not the ones read before);
    # the state loaded is one step further than opt's own
    _grads(ref, xs[0])
    ref_opt.step()
    with torch.no_grad():
        for a, b in zip(ref.parameters(), net.parameters()):
            b.copy_(a)
    opt.load_state_dict(copy.deepcopy(ref_opt.state_dict()))
    for x in xs[:3]:
        for n in (ref, net):
            _grads(n, x)
        ref_opt.step()
        fast.step()
    assert len(calls) == 1
    for a, b in zip(ref.parameters(), net.parameters()):
        assert torch.equal(a, b)
    for a, b in zip(ref_opt.state.values(), opt.state.values()):
        assert all(torch.equal(a[k], b[k]) for k in ("exp_avg", "exp_avg_sq", "step"))
    assert float(next(iter(opt.state.values()))["step"]) == 10


def test_fused_adam_step_falls_back_to_the_optimiser_where_it_does_not_apply():
    from coher_kit.train.runtime.kernels import FusedAdamStep

    (ref, net), _ = _adam_pair()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, fused=True, amsgrad=True)
    ref_opt = torch.optim.Adam(ref.parameters(), lr=1e-3, fused=True, amsgrad=True)
    fast = FusedAdamStep(opt)
    x = torch.randn(4, 5)
    for _ in range(3):
        for n in (ref, net):
            _grads(n, x)
        ref_opt.step()
        fast.step()
    for a, b in zip(ref.parameters(), net.parameters()):
        assert torch.equal(a, b)


def test_saved_states_keep_their_structure_and_module_metadata_on_the_cpu():
    from coher_kit.train.ddpg import to_cpu

    agent = DDPGAgent(3, 2, 2, small_cfg(), torch.device("cpu"))
    try:
        agent.update(batch(np.random.default_rng(0)))
        live = agent.actor.state_dict()
        saved = agent.state_dict()
        # CPU tensors are not copied; a module's state keeps its version record for load_state_dict
        assert all(saved["actor"][k].data_ptr() == live[k].data_ptr() for k in live)
        assert saved["actor"]._metadata == live._metadata
        assert saved["actor_opt"]["param_groups"] == agent.actor_opt.state_dict()["param_groups"]
        nested = to_cpu({"a": (torch.ones(1), [torch.zeros(2), 3]), "b": "x"})
        assert isinstance(nested["a"], tuple) and isinstance(nested["a"][1], list) and nested["b"] == "x"
        other = DDPGAgent(3, 2, 2, small_cfg(), torch.device("cpu"))
        other.load_state_dict(saved)
        assert all(torch.equal(p, q) for p, q in zip(agent.critic.parameters(), other.critic.parameters()))
        other.close()
    finally:
        agent.close()


def test_bf16_on_a_gpu_without_bfloat16_units_is_named(monkeypatch):
    from coher_kit.train.runtime.kernels import gpu_bf16_problem

    cuda = torch.device("cuda")
    asked = []
    monkeypatch.setattr(torch.cuda, "get_device_name", lambda device=None: "Tesla V100")
    monkeypatch.setattr(torch.cuda, "get_device_capability", lambda device=None: asked.append(device) or (7, 0))
    assert gpu_bf16_problem(torch.device("cuda", 1), "bf16").startswith("precision bf16 on Tesla V100: it has no bfloat16 units")
    assert asked == [torch.device("cuda", 1)]  # the agent's GPU, not the current one
    assert gpu_bf16_problem(cuda, "fp32") is None and gpu_bf16_problem(torch.device("cpu"), "bf16") is None
    monkeypatch.setattr(torch.cuda, "get_device_capability", lambda device=None: (8, 0))
    assert gpu_bf16_problem(cuda, "bf16") is None  # Ampere and later: native bfloat16


needs_onednn = pytest.mark.skipif(not onednn_available(), reason="this torch build has no oneDNN")


@needs_onednn
@pytest.mark.parametrize("frozen", [False, True])
def test_onednn_layers_give_the_default_paths_outputs_and_gradients_in_fp32(frozen):
    from coher_kit.train.networks import Critic

    torch.manual_seed(0)
    blas = Critic(5, 2, (64, 48))
    onednn = Critic(5, 2, (64, 48), kernel="onednn")
    onednn.load_state_dict(blas.state_dict())  # same keys, same weights
    x, a = torch.randn(100, 5), torch.randn(100, 2, requires_grad=True)
    grads = []
    for net in (blas, onednn):
        q = net(x, a, frozen=frozen)
        params = [] if frozen else list(net.parameters())
        grads.append((q.detach(), *torch.autograd.grad(q.square().sum(), [a, *params])))
    for exact, other in zip(*grads):
        torch.testing.assert_close(other, exact, rtol=1e-5, atol=1e-5)
    assert len(grads[0]) == (2 if frozen else 2 + len(list(blas.parameters())))
    if frozen:  # the weights are constants: asking for their gradient finds none
        q = onednn(x, a, frozen=True)
        assert torch.autograd.grad(q.sum(), list(onednn.parameters()), allow_unused=True) == (None,) * 6
    with torch.no_grad():  # acting and the target nets: the products without the autograd records
        torch.testing.assert_close(onednn(x, a), blas(x, a), rtol=1e-5, atol=1e-5)


@needs_onednn
def test_onednn_updates_stay_with_the_default_path_and_are_deterministic():
    fast, s_fast = _trained(TrainConfig(hidden_sizes=(64, 64), cpu_linear="onednn"), steps=3)
    again, s_again = _trained(TrainConfig(hidden_sizes=(64, 64), cpu_linear="onednn"), steps=3)
    seq, s_seq = _trained(TrainConfig(hidden_sizes=(64, 64), cpu_linear="onednn", parallel_grads=False), steps=3)
    blas, s_blas = _trained(TrainConfig(hidden_sizes=(64, 64)), steps=3)
    assert fast.actor.net.kernel == fast.critic.net.kernel == "onednn" and blas.actor.net.kernel == "blas"
    assert s_fast == s_again == s_seq  # same seed, same numbers; two gradient threads or one
    for p, q, r in zip(fast.critic.parameters(), again.critic.parameters(), seq.critic.parameters()):
        assert torch.equal(p, q) and torch.equal(p, r)
    for i in range(3):
        for k in ("critic_loss", "actor_loss", "q_mean"):
            assert s_fast[i][k] == pytest.approx(s_blas[i][k], rel=1e-4, abs=1e-6)
    for net in ("actor", "critic"):
        for p, q in zip(getattr(fast, net).parameters(), getattr(blas, net).parameters()):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)


def test_the_linear_kernel_is_onednn_only_for_fp32_on_a_cpu(monkeypatch):
    from coher_kit.train.runtime import kernels as runtime
    from coher_kit.train.runtime.kernels import ONEDNN_MISSING_MESSAGE, linear_kernel
    from coher_kit.train.networks import Actor

    cpu, gpu = torch.device("cpu"), torch.device("cuda")
    monkeypatch.setattr(runtime, "onednn_available", lambda: True)
    assert linear_kernel(TrainConfig(cpu_linear="onednn"), cpu) == "onednn"
    assert linear_kernel(TrainConfig(cpu_linear="onednn", precision="bf16"), cpu) == "blas"
    assert linear_kernel(TrainConfig(cpu_linear="onednn"), gpu) == "blas"
    assert linear_kernel(TrainConfig(), cpu) == "blas"
    monkeypatch.setattr(runtime, "onednn_available", lambda: False)
    assert linear_kernel(TrainConfig(), cpu) == "blas"
    with pytest.raises(ValueError, match="no oneDNN"):
        linear_kernel(TrainConfig(cpu_linear="onednn"), cpu)
    with pytest.raises(ValueError) as err:
        DDPGAgent(3, 2, 2, TrainConfig(hidden_sizes=(8,), cpu_linear="onednn"), cpu)
    assert str(err.value) == ONEDNN_MISSING_MESSAGE
    with pytest.raises(ValueError, match="unknown linear kernel 'mkl'"):
        Actor(3, 2, (8,), kernel="mkl")


@needs_onednn
def test_onednn_actor_with_its_tanh_gives_the_default_paths_gradients():
    from coher_kit.train.networks import Actor

    torch.manual_seed(1)
    blas, onednn = Actor(6, 3, (40, 30, 20)), Actor(6, 3, (40, 30, 20), kernel="onednn")
    onednn.load_state_dict(blas.state_dict())
    x = torch.randn(70, 6, requires_grad=True)  # an input that wants its gradient too
    got = []
    for net in (blas, onednn):
        y = net(x)
        got.append((y.detach(), *torch.autograd.grad((y * torch.linspace(-1, 1, 3)).sum(), [x, *net.parameters()])))
    assert len(got[1]) == 2 + 8
    for exact, other in zip(*got):
        torch.testing.assert_close(other, exact, rtol=1e-5, atol=1e-6)
    assert got[1][0].abs().max() <= 1.0 and not torch.equal(got[1][1], torch.zeros_like(x))


@needs_onednn
def test_small_passes_without_autograd_keep_to_the_default_kernels(monkeypatch):
    from coher_kit.train import networks
    from coher_kit.train.runtime import kernels as runtime

    calls = []
    real = runtime.onednn_linear
    monkeypatch.setattr(runtime, "onednn_linear", lambda *a: calls.append(a[0].shape[0]) or real(*a))
    torch.manual_seed(2)
    blas, onednn = networks.Actor(6, 3, (16,)), networks.Actor(6, 3, (16,), kernel="onednn")
    onednn.load_state_dict(blas.state_dict())
    with torch.no_grad():
        small = torch.randn(runtime.ONEDNN_MIN_ROWS - 1, 6)
        assert torch.equal(onednn(small), blas(small)) and calls == []  # acting: bit for bit the default
        onednn(torch.randn(runtime.ONEDNN_MIN_ROWS, 6))
    assert calls == [runtime.ONEDNN_MIN_ROWS] * 2
    onednn(torch.randn(2, 6))  # autograd records: oneDNN whatever the rows
    assert calls[2:] == [2, 2]


def test_with_n_step_targets_the_normaliser_sees_the_next_observation_not_the_one_n_steps_on():
    """The code updates the normaliser with [o_t, g] and [o_t+1, g]; an n-step batch bootstraps
    from o_t+k, which must not replace o_t+1 there (with n_step 1 both are the same)."""
    from tests.train.test_replay import episode, make

    buf = make(capacity=4, n_step=3)
    for tag in (0, 10, 20, 30):
        buf.add(*episode(tag))
    b = buf.sample(256, np.random.default_rng(4))
    assert (b.o2[:, 1] != b.o_next[:, 1]).any()  # some samples bootstrap more than one step on
    agent = DDPGAgent(3, 2, 2, small_cfg(n_step=3), torch.device("cpu"))
    agent.update_normalizer(b)
    want = RunningNormalizer(5)
    want.update(np.concatenate([b.o, b.g], -1))
    want.update(np.concatenate([b.o_next, b.g], -1))
    assert np.array_equal(agent.normalizer.mean, want.mean) and np.array_equal(agent.normalizer.std, want.std)


# --- the behaviour-cloning loss -------------------------------------------------------------


@pytest.fixture
def one_thread():
    """Small networks: one torch thread (two threads lose to the spin-waits on a busy machine)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _bc_agent(**kw) -> DDPGAgent:
    torch.manual_seed(0)
    cfg = TrainConfig(hidden_sizes=(32, 32), torch_threads=1, parallel_grads=False, demo_episodes=1,
                      demo_batch_size=8, batch_size=32, **kw)
    return DDPGAgent(5, 2, 3, cfg, torch.device("cpu"))


def _bc_batch(n: int, rng: np.random.Generator, a: np.ndarray | None = None) -> ReplaySamples:
    o, g = rng.normal(size=(n, 5)).astype(np.float32), rng.normal(size=(n, 2)).astype(np.float32)
    a = rng.uniform(-1, 1, size=(n, 3)).astype(np.float32) if a is None else a
    zeros = np.zeros(n, np.float32)
    return ReplaySamples(o, g, a, -np.ones(n, np.float32), o, np.full(n, 0.98, np.float32), np.ones(n, np.int64),
                         -np.ones(n, np.float32), o, g, np.zeros(n, np.int64), np.zeros(n, np.int64),
                         np.zeros(n, np.int64), zeros.astype(bool))


@pytest.mark.usefixtures("one_thread")
def test_the_q_filter_clones_only_the_actions_the_critic_prefers():
    agent = _bc_agent()
    batch = _bc_batch(32, np.random.default_rng(1))
    x, a = agent._input(batch.o, batch.g), torch.as_tensor(batch.a)
    _, _, _, stats = agent._actor_grads(x, a, 8)
    with torch.no_grad():
        pi = agent.actor(x[-8:])
        better = (agent.critic(x[-8:], a[-8:]) > agent.critic(x[-8:], pi)).float()
        want = torch.sum(better * (pi - a[-8:]) ** 2).item()
    assert 0.0 < better.mean().item() < 1.0  # the filter passes some and stops others here
    assert stats["q_filter_pass"] == pytest.approx(better.mean().item())
    assert stats["bc_loss"] == pytest.approx(want, rel=1e-5)
    unfiltered = _bc_agent(q_filter=False)
    _, _, _, all_stats = unfiltered._actor_grads(x, a, 8)
    assert all_stats["q_filter_pass"] == 1.0
    assert all_stats["bc_loss"] == pytest.approx(torch.sum((pi - a[-8:]) ** 2).item(), rel=1e-5)


@pytest.mark.usefixtures("one_thread")
def test_the_cloning_loss_changes_the_actor_gradients_only_through_the_demonstrations():
    agent = _bc_agent(q_filter=False)
    batch = _bc_batch(32, np.random.default_rng(2))
    x, a = agent._input(batch.o, batch.g), torch.as_tensor(batch.a)
    plain = agent._actor_grads(x, a, 0)[2]
    with torch.no_grad():  # demonstrated actions equal to the actor's: no cloning gradient
        a_own = a.clone()
        a_own[-8:] = agent.actor(x[-8:])
    same = agent._actor_grads(x, a_own, 8)[2]
    other = agent._actor_grads(x, a, 8)[2]
    for p, s, o in zip(plain, same, other):
        torch.testing.assert_close(s, p)
    assert any(not torch.allclose(p, o) for p, o in zip(plain, other))


@pytest.mark.usefixtures("one_thread")
def test_the_actor_learns_the_demonstrated_actions():
    agent = _bc_agent(q_filter=False, bc_weight=10.0, actor_lr=3e-3)
    rng = np.random.default_rng(3)
    batch = _bc_batch(32, rng)
    # the demonstrations act as a fixed function of the observation
    target = np.tanh(batch.o[:, :3] - batch.g[:, :1]).astype(np.float32)
    batch = batch._replace(a=np.concatenate([batch.a[:-8], target[-8:]]))
    x = agent._input(batch.o[-8:], batch.g[-8:])
    with torch.no_grad():
        before = float(torch.mean((agent.actor(x) - torch.as_tensor(target[-8:])) ** 2))
    for _ in range(300):
        agent.update(batch, demo_n=8)
    with torch.no_grad():
        after = float(torch.mean((agent.actor(x) - torch.as_tensor(target[-8:])) ** 2))
    assert after < 0.05 * before, (before, after)


# --- the update's plumbing: per-sample targets, the update count, the threads ----------------


def test_the_critic_loss_is_the_mean_squared_error_of_each_samples_own_target():
    """Rewards and discounts differ per sample: each target pairs its own r and gamma^k (a [n] vector
    against the [n, 1] Q values would broadcast into every pair)."""
    torch.manual_seed(0)
    agent = DDPGAgent(3, 2, 2, small_cfg(gamma=0.9, n_step=3), torch.device("cpu"))
    rng = np.random.default_rng(4)
    b = batch(rng)._replace(r=rng.uniform(-2.7, 0, 8).astype(np.float32),
                            discount=np.array([0.9, 0.81, 0.729] * 2 + [0.9, 0.81], np.float32))
    x, x2 = agent._input(b.o, b.g), agent._input(b.o2, b.g)
    with torch.no_grad():
        q = agent.critic(x, torch.as_tensor(b.a))
        q2 = agent.critic_target(x2, agent.actor_target(x2)).clamp(-10.0, 0.0)
        y = torch.as_tensor(b.r)[:, None] + torch.as_tensor(b.discount)[:, None] * q2
    stats = agent.update(b)
    assert stats["critic_loss"] == pytest.approx(torch.mean((q - y) ** 2).item(), rel=1e-5)
    assert "bc_loss" not in stats  # no demonstrations unless asked for
    agent.update(b)
    agent.update(b)
    assert agent.updates == 3


def test_n_step_max_with_two_steps_takes_the_larger_target():
    torch.manual_seed(0)
    agent = DDPGAgent(3, 2, 2, small_cfg(gamma=0.9, n_step=2, n_step_max=True), torch.device("cpu"))
    b = batch(np.random.default_rng(5))._replace(discount=np.full(8, 0.81, np.float32), r1=np.zeros(8, np.float32))
    seen = []
    agent._target = lambda *args: seen.append(args[3]) or DDPGAgent._target(agent, *args)
    agent.update(b)
    assert seen[0] is not None  # the 1-step pair is built for n_step 2 as well


def _pool_threads() -> set[str]:
    import threading

    return {t.name for t in threading.enumerate() if t.name.startswith("coher-actor-grads")}


def test_parallel_follows_the_argument_over_the_config():
    rng = np.random.default_rng(6)
    off = DDPGAgent(3, 2, 2, small_cfg(parallel_grads=False), torch.device("cpu"))
    on = DDPGAgent(3, 2, 2, small_cfg(parallel_grads=True), torch.device("cpu"))
    try:
        off.update(batch(rng))
        on.update(batch(rng), parallel=False)
        assert off._grad_pool is None and on._grad_pool is None
        on.update(batch(rng))  # the config's choice when the argument is not given
        assert on._grad_pool is not None and _pool_threads()  # the actor's gradients on a named thread
        off.update(batch(rng), parallel=True)
        assert off._grad_pool is not None
    finally:
        off.close()
        on.close()


@pytest.mark.usefixtures("one_thread")
def test_parallel_gradients_keep_the_demonstrations_and_the_one_step_targets():
    rng = np.random.default_rng(7)
    b = _bc_batch(32, rng)._replace(r1=np.zeros(32, np.float32), discount=np.full(32, 0.9**3, np.float32))
    runs = {}
    for parallel in (False, True):
        agent = _bc_agent(n_step=3, n_step_max=True)
        try:
            runs[parallel] = [agent.update(b, parallel=parallel, demo_n=8) for _ in range(3)]
        finally:
            agent.close()
    assert runs[True] == runs[False] and "bc_loss" in runs[True][0]


@pytest.mark.usefixtures("one_thread")
def test_a_demonstrated_action_equal_to_the_actors_is_not_cloned():
    agent = _bc_agent()
    b = _bc_batch(32, np.random.default_rng(8))
    x = agent._input(b.o, b.g)
    with torch.no_grad():
        a = torch.as_tensor(b.a).clone()
        a[-8:] = agent.actor(x[-8:])  # the critic rates both the same: not better, so not cloned
    assert agent._actor_grads(x, a, 8)[3]["q_filter_pass"] == 0.0
