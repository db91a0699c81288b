"""A hand-written PyTorch TD3 loop (CleanRL's shape) recorded with rlscape.Recorder and
analysed by rlscape; the Recorder's refusals of bad input; a recording process killed outright."""

import copy
import os
import signal
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import torch.nn as nn
import torch.nn.functional as F

import rlscape

STEPS, START, BATCH = 3000, 500, 128
GAMMA, TAU, POLICY_NOISE, NOISE_CLIP, POLICY_FREQ = 0.99, 0.005, 0.2, 0.5, 2


def mlp(n_in, n_out, tanh=False):
    layers = [nn.Linear(n_in, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU(), nn.Linear(64, n_out)]
    return nn.Sequential(*(layers + [nn.Tanh()] if tanh else layers))


class Actor(nn.Module):
    """CleanRL's TD3 actor: tanh output scaled to the action bound."""

    def __init__(self, n, m, bound):
        super().__init__()
        self.net = mlp(n, m, tanh=True)
        self.register_buffer("action_scale", th.full((m,), bound))

    def forward(self, x):
        return self.net(x) * self.action_scale


def td3_targets(actor_t, q1_t, q2_t, next_obs, rewards, dones, eps, bound):
    """The loop's own target: clipped noise on the target actor, the smaller target critic."""
    with th.no_grad():
        noise = (eps * POLICY_NOISE).clamp(-NOISE_CLIP, NOISE_CLIP) * bound
        next_actions = (actor_t(next_obs) + noise).clamp(-bound, bound)
        x = th.cat([next_obs, next_actions], 1)
        q_next = th.min(q1_t(x), q2_t(x)).reshape(-1)
        return rewards + (1 - dones) * GAMMA * q_next, next_actions


@pytest.fixture(scope="module")
def td3(tmp_path_factory):
    """3000 steps of TD3 on Pendulum-v1, recorded every 250 steps, with the final reference
    batch and its targets computed by the loop's own code. Returns the run and the networks."""
    d = tmp_path_factory.mktemp("cleanrl")
    th.manual_seed(0)
    rng = np.random.default_rng(0)
    env = gym.make("Pendulum-v1")
    n, m = env.observation_space.shape[0], env.action_space.shape[0]
    bound = float(env.action_space.high[0])
    actor = Actor(n, m, bound)
    q1, q2 = mlp(n + m, 1), mlp(n + m, 1)
    actor_t, q1_t, q2_t = copy.deepcopy(actor), copy.deepcopy(q1), copy.deepcopy(q2)
    q_opt = th.optim.Adam(list(q1.parameters()) + list(q2.parameters()), lr=1e-3)
    a_opt = th.optim.Adam(actor.parameters(), lr=1e-3)
    buf = {k: np.zeros((STEPS, w), np.float32) for k, w in [("obs", n), ("act", m), ("rew", 1), ("next", n), ("done", 1)]}
    rec = rlscape.Recorder(
        d / "run",
        rlscape.spec_from_module(q1),
        rlscape.spec_from_module(actor.net, output_scale=bound),
        GAMMA,
        action_low=env.action_space.low,
        action_high=env.action_space.high,
        snapshots=["critic", "critic2", "critic_target", "critic2_target", "actor", "actor_target"],
        critic_loss="sum",  # qf1_loss + qf2_loss
        environment="gymnasium:Pendulum-v1",
        algorithm="cleanrl-td3",
        seed=0,
    )

    def snapshot(step):
        rec.snapshot(step, critic=q1, critic2=q2, critic_target=q1_t, critic2_target=q2_t,
                     actor=actor.net, actor_target=actor_t.net)

    snapshot(0)
    obs, _ = env.reset(seed=0)
    ep_ret, ep_len = 0.0, 0
    for step in range(1, STEPS + 1):
        if step <= START:
            action = env.action_space.sample()
        else:
            with th.no_grad():
                action = actor(th.as_tensor(obs[None], dtype=th.float32))[0].numpy()
            action = (action + rng.normal(0, 0.1 * bound, m)).clip(-bound, bound).astype(np.float32)
        nxt, reward, term, trunc, _ = env.step(action)
        i = step - 1
        buf["obs"][i], buf["act"][i], buf["rew"][i], buf["next"][i], buf["done"][i] = obs, action, reward, nxt, term
        rec.log_step(step, reward, action)
        ep_ret, ep_len = ep_ret + reward, ep_len + 1
        obs = nxt
        if term or trunc:
            rec.log_episode(ep_len, ep_ret, failed=term)
            obs, _ = env.reset()
            ep_ret, ep_len = 0.0, 0
        if step > START:
            idx = rng.integers(0, step, BATCH)
            b = {k: th.as_tensor(v[idx]) for k, v in buf.items()}
            y, _ = td3_targets(actor_t, q1_t, q2_t, b["next"], b["rew"].reshape(-1), b["done"].reshape(-1),
                               th.randn(BATCH, m), bound)
            x = th.cat([b["obs"], b["act"]], 1)
            qf1_loss = F.mse_loss(q1(x).reshape(-1), y)
            qf2_loss = F.mse_loss(q2(x).reshape(-1), y)
            q_opt.zero_grad()
            (qf1_loss + qf2_loss).backward()
            q_opt.step()
            if step % POLICY_FREQ == 0:
                actor_loss = -q1(th.cat([b["obs"], actor(b["obs"])], 1)).mean()
                a_opt.zero_grad()
                actor_loss.backward()
                a_opt.step()
                with th.no_grad():
                    for net, tgt in ((actor, actor_t), (q1, q1_t), (q2, q2_t)):
                        for p, tp in zip(net.parameters(), tgt.parameters()):
                            tp.mul_(1 - TAU).add_(TAU * p)
        if step % 250 == 0:
            snapshot(step)
    # the final reference batch: 64 transitions, fresh draws, the loop's own target formula
    idx = np.sort(np.random.default_rng(7).choice(STEPS, 64, replace=False))
    b = {k: th.as_tensor(v[idx]) for k, v in buf.items()}
    eps = th.as_tensor(np.random.default_rng(8).standard_normal((64, m)), dtype=th.float32)
    y, a2 = td3_targets(actor_t, q1_t, q2_t, b["next"], b["rew"].reshape(-1), b["done"].reshape(-1), eps, bound)
    rec.reference("final", b["obs"], b["act"], b["rew"].reshape(-1), b["next"], b["done"].reshape(-1), y,
                  next_actions=a2, next_noise=eps, step=STEPS)
    assert rec.close() == "complete"
    return d / "run", dict(q1=q1, q2=q2, actor=actor, batch=b, y=y)


def test_a_cleanrl_td3_loop_recorded_gives_its_own_critic_and_actor_losses(td3):
    run_dir, nets = td3
    q1, q2, actor, b, y = nets["q1"], nets["q2"], nets["actor"], nets["batch"], nets["y"]
    run = rlscape.load_run(run_dir)
    assert run.status == "complete" and list(run.step) == list(range(0, STEPS + 1, 250))
    assert run.snapshots["critic"].dtype == np.float32  # torch's precision, stored as it is
    # the loop's critic loss qf1_loss + qf2_loss at the reference, in its own float32 and in float64
    x = th.cat([b["obs"], b["act"]], 1)
    for precision, dtype, rtol in (("f64", th.float64, 1e-10), ("run", th.float32, 1e-5)):
        land = rlscape.landscape(run_dir, grid=13, precision=precision)
        with th.no_grad():
            c1, c2 = copy.deepcopy(q1).to(dtype), copy.deepcopy(q2).to(dtype)
            want = float(F.mse_loss(c1(x.to(dtype)).reshape(-1), y.to(dtype)) + F.mse_loss(c2(x.to(dtype)).reshape(-1), y.to(dtype)))
        assert abs(land.loss_at_reference - want) <= rtol * want, (precision, land.loss_at_reference, want)
        # elsewhere on the plane: both critics perturbed, recomputed in PyTorch
        p = sum(t.numel() for t in q1.parameters())
        n = len(land.alpha)
        for i, j in [(0, 0), (n - 1, 0), (n - 1, n - 1), (2, 9), (7, 3), (n // 2, 0)]:
            w = land.weights(i, j)
            with th.no_grad():
                th.nn.utils.vector_to_parameters(th.as_tensor(w[:p], dtype=dtype), c1.parameters())
                th.nn.utils.vector_to_parameters(th.as_tensor(w[p:], dtype=dtype), c2.parameters())
                yy = y.double()
                want = float(((c1(x.to(dtype)).double().reshape(-1) - yy) ** 2).mean() + ((c2(x.to(dtype)).double().reshape(-1) - yy) ** 2).mean())
            assert abs(land.loss[i, j] - want) <= rtol * want, (precision, i, j, land.loss[i, j], want)
    # the actor loss −Q₁(s, π(s)) of the loop, at the reference
    a = rlscape.landscape(run_dir, grid=9, net="actor")
    with th.no_grad():
        want = float(-q1(th.cat([b["obs"], actor(b["obs"])], 1)).mean())
    assert abs(a.loss_at_reference - want) <= 1e-5 * abs(want), (a.loss_at_reference, want)
    # episodes: Pendulum truncates at 200 steps
    assert list(run.episodes["steps"]) == [200] * (STEPS // 200)
    assert run.episodes["failed"].sum() == 0
    v = rlscape.views(run_dir)
    assert v["saturation"]["high"] == [2.0] and v["performance"] is None


def spec():
    return rlscape.mlp_spec([3 + 1, 8, 1]), rlscape.mlp_spec([3, 8, 1], head="tanh", output_scale=2.0)


def recorder(path, **kw):
    c, a = spec()
    return rlscape.Recorder(path, c, a, 0.99, action_low=-2.0, action_high=2.0, **kw)


def test_bad_input_gets_a_python_error_naming_what_to_change(tmp_path):
    r = recorder(tmp_path / "run")
    critic, actor = mlp(4, 1), mlp(3, 1, tanh=True)
    good = dict(critic=np.zeros(49, np.float32), actor=np.zeros(41, np.float32))
    # a tensor of the wrong shape, or dtype
    with pytest.raises(ValueError, match=r"snapshot tensor `critic` has 48 values; its network has 49"):
        r.snapshot(1, critic=np.zeros(48, np.float32), actor=good["actor"])
    with pytest.raises(ValueError, match=r"`actor` is an array of dtype int64"):
        r.snapshot(1, critic=good["critic"], actor=np.zeros(41, np.int64))
    # a state dict that is not an MLP of the declared spec
    with pytest.raises(ValueError, match=r"key '0.weight' has shape \(64, 4\); layer 0 of the spec \[4, 8, 1\] needs a weight of shape \(8, 4\)"):
        r.snapshot(1, critic=mlp(4, 1).state_dict(), actor=good["actor"])
    sd = nn.Sequential(nn.Linear(4, 8), nn.BatchNorm1d(8), nn.ReLU(), nn.Linear(8, 1)).state_dict()
    with pytest.raises(ValueError, match=r"key '1.running_mean' is not a Linear layer's weight or bias"):
        r.snapshot(1, critic=sd, actor=good["actor"])
    # a network that was not declared
    with pytest.raises(ValueError, match=r"`critic2` was not declared"):
        r.snapshot(1, critic2=good["critic"], **good)
    r.snapshot(1, **good)
    # a non-finite value in a reference batch
    M = 4
    batch = dict(states=np.zeros((M, 3)), actions=np.zeros((M, 1)), rewards=np.zeros(M),
                 next_states=np.zeros((M, 3)), dones=np.zeros(M), td_targets=np.zeros(M))
    bad = dict(batch, td_targets=np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"reference `final`: tensor `td_targets` has a non-finite value \(NaN\) at index 1"):
        r.reference("final", **bad)
    with pytest.raises(ValueError, match=r"`states` has shape \[4, 2\]; expected \(M, 3\)"):
        r.reference("final", **dict(batch, states=np.zeros((M, 2))))
    with pytest.raises(ValueError, match=r'reference label "middle"'):
        r.reference("middle", **batch)
    assert not (tmp_path / "run" / "reference" / "final.safetensors").exists()
    r.reference("final", **batch)
    assert r.close() == "complete"
    # an out directory that already holds another run
    with pytest.raises(ValueError, match=r"already holds a run"):
        recorder(tmp_path / "run")
    # (pytest.raises(ValueError) would not catch pyo3's PanicException, a BaseException: none of
    # these crossed into Python as a Rust panic)


def test_a_bad_spec_or_action_space_is_refused_before_anything_is_written(tmp_path):
    c, a = spec()
    with pytest.raises(ValueError, match=r"the critic must take concat\(state, action\)"):
        rlscape.Recorder(tmp_path / "a", rlscape.mlp_spec([5, 8, 1]), rlscape.mlp_spec([3, 8, 1]), 0.99,
                         action_low=-1, action_high=1)
    with pytest.raises(ValueError, match=r"analysis.gamma: 1.5 must lie in \[0, 1\]"):
        rlscape.Recorder(tmp_path / "b", c, a, 1.5, action_low=-1, action_high=1)
    with pytest.raises(ValueError, match=r"`action_high` = \[1, 2\]: give one number or 1"):
        rlscape.Recorder(tmp_path / "c", c, a, 0.9, action_low=-1, action_high=[1, 2])
    with pytest.raises(ValueError, match=r"analysis.action.low: component 0: \[2, -2\]"):
        rlscape.Recorder(tmp_path / "d", c, a, 0.9, action_low=2, action_high=-2)
    # JSON has no NaN: a non-finite number is named before the header is written
    for name, kw in [("gamma", {}), ("signal_divisor", {"signal_divisor": float("inf")}),
                     ("dt", {"dt": float("nan")})]:
        g = float("nan") if name == "gamma" else 0.9
        with pytest.raises(ValueError, match=rf"^{name} = (nan|inf): give a finite number"):
            rlscape.Recorder(tmp_path / "e", c, a, g, action_low=-1, action_high=1, **kw)
    with pytest.raises(ValueError, match=r"a value of the header .* is NaN or infinite"):
        rlscape.Recorder(tmp_path / "e", c, a, 0.9, action_low=-1, action_high=1, config={"x": float("nan")})
    assert not any((tmp_path / x).exists() for x in "abcde")


def test_a_killed_recording_process_leaves_a_readable_interrupted_run(tmp_path):
    run = tmp_path / "run"
    code = textwrap.dedent(f"""
        import os, signal, numpy as np, rlscape
        c, a = rlscape.mlp_spec([4, 8, 1]), rlscape.mlp_spec([3, 8, 1], head="tanh", output_scale=2.0)
        r = rlscape.Recorder({str(run)!r}, c, a, 0.99, action_low=-2.0, action_high=2.0)
        g = np.random.default_rng(0)
        for k in range(5):
            r.log_step(k + 1, -1.0, [0.5])
            r.snapshot(k, critic=g.normal(size=49).astype(np.float32), actor=g.normal(size=41).astype(np.float32))
            if k == 3:
                M = 8
                r.reference("final", g.normal(size=(M, 3)), g.uniform(-2, 2, (M, 1)), -g.random(M),
                            g.normal(size=(M, 3)), np.zeros(M), g.normal(size=M), step=3)
        r.log_step(6, -1.0, [0.5])  # logged after the last checkpoint: not read
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    p = subprocess.run([sys.executable, "-c", code])
    assert p.returncode == -signal.SIGKILL
    r = rlscape.load_run(run)
    assert r.status == "interrupted"
    assert r.snapshots["critic"].shape == (5, 49) and len(r.steps["step"]) == 5
    for net in ("critic", "actor"):
        land = rlscape.landscape(run, grid=7, net=net)
        assert land.json["run_status"] == "interrupted" and land.json["reference_snapshot"] == 3
