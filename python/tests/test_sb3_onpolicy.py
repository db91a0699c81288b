"""Stable-Baselines3's PPO and A2C (Pendulum-v1, CartPole-v1) and DQN (CartPole-v1) recorded by
RlscapeCallback, and a CleanRL-style continuous PPO loop recorded by rlscape.Recorder.

Every check compares with SB3's own code (``policy.evaluate_actions``, ``predict_values``, the
lines of ``train()``) or a PyTorch recomputation, with the recorded weights loaded into SB3's
networks — never with what the recorder wrote alone:
(a) the run reads, its snapshots reload into SB3's policy exactly, and the rollout batch is the
    buffer SB3's update saw (old values and log-probabilities of the rollout's snapshot, GAE);
(b) the critic landscape's centre is SB3's value loss (DQN: its Huber TD loss);
(c) the actor landscape's centre is SB3's policy loss at ratio 1;
(d) an off-centre grid point (read from landscape.safetensors and landscape.json) is the same
    loss with the perturbed weights;
(e) the trust-region grids are 0 at the centre and the closed-form KL and clip fraction off it.
(b)–(e) need crates/landscape's on-policy losses: they carry the ``onpolicy_landscape`` marker.
"""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import torch.nn as nn
import torch.nn.functional as F
from safetensors.numpy import load_file
from stable_baselines3 import A2C, DQN, PPO
from stable_baselines3.common.env_util import make_vec_env
from torch.distributions import Categorical, Normal, kl_divergence

import rlscape
from rlscape.sb3 import RlscapeCallback

landscape_test = pytest.mark.onpolicy_landscape
GRID = 9
OFF = (1, GRID - 3)  # an off-centre grid point


# ---- recording ----------------------------------------------------------------------------------

ON_POLICY = {
    "ppo-pendulum": (PPO, "Pendulum-v1", 1536, dict(n_steps=512, batch_size=128, n_epochs=2, ent_coef=0.01, clip_range_vf=0.2)),
    "a2c-pendulum": (A2C, "Pendulum-v1", 768, dict(n_steps=256, ent_coef=0.01, normalize_advantage=True)),
    "ppo-cartpole": (PPO, "CartPole-v1", 768, dict(n_steps=256, batch_size=64, n_epochs=2, ent_coef=0.01)),
    "a2c-cartpole": (A2C, "CartPole-v1", 512, dict(n_steps=128, ent_coef=0.01)),
}


@pytest.fixture(scope="module", params=list(ON_POLICY))
def onpolicy(request, tmp_path_factory):
    cls, env, steps, kw = ON_POLICY[request.param]
    d = tmp_path_factory.mktemp(request.param)
    model = cls("MlpPolicy", env, seed=0, device="cpu", **kw)
    cb = RlscapeCallback(d / "run", reference_steps=[steps // 2], seed=3)
    model.learn(steps, callback=cb)
    model.save(d / "model.zip")
    return request.param, d, cls.load(d / "model.zip", device="cpu")


@pytest.fixture(scope="module")
def dqn(tmp_path_factory):
    d = tmp_path_factory.mktemp("dqn")
    model = DQN("MlpPolicy", "CartPole-v1", seed=0, device="cpu", learning_starts=200, buffer_size=5000,
                target_update_interval=250, train_freq=4)
    model.learn(1500, callback=RlscapeCallback(d / "run", snapshot_every=250, reference_steps=[1000], reference_size=128, seed=3))
    model.save(d / "model.zip")
    return d, DQN.load(d / "model.zip", device="cpu")


def f32(a):
    return th.as_tensor(np.asarray(a), dtype=th.float32)


def critic_params(policy):
    return list(policy.mlp_extractor.value_net.parameters()) + list(policy.value_net.parameters())


def actor_params(policy):
    ps = list(policy.mlp_extractor.policy_net.parameters()) + list(policy.action_net.parameters())
    return ps + ([policy.log_std] if hasattr(policy, "log_std") else [])


def load(params, row):
    with th.no_grad():
        th.nn.utils.vector_to_parameters(f32(row), params)


def vec(params):
    return th.nn.utils.parameters_to_vector(params).detach().numpy()


def rollout_index(run, label="final"):
    """The snapshot a rollout batch names: the first at its step (taken before the update)."""
    t = int(run.references[label]["step"][0])
    return int(np.flatnonzero(run.step == t)[0])


def evaluate(model, b):
    """SB3's policy.evaluate_actions on the batch, as train() calls it."""
    actions = f32(b["actions"])
    if model.action_space.__class__.__name__ == "Discrete":
        actions = actions.long().flatten()
    with th.no_grad():
        v, logp, ent = model.policy.evaluate_actions(f32(b["states"]), actions)
    return v.flatten(), logp, ent


def test_an_on_policy_run_reads_and_its_snapshots_reload_into_sb3s_policy(onpolicy):
    name, d, _ = onpolicy
    cls, _, steps, kw = ON_POLICY[name]
    model = cls.load(d / "model.zip", device="cpu")  # fresh: other tests load weights into theirs
    run = rlscape.load_run(d / "run")
    n_steps = kw["n_steps"]
    assert run.status == "complete" and run.manifest["algorithm"] == f"sb3:{cls.__name__}"
    # the initialisation, then per rollout its weights and the update's, at the same step
    ends = list(range(n_steps, steps + 1, n_steps))
    assert list(run.step) == [0] + [t for t in ends for _ in (0, 1)]
    half = next(t for t in ends if t >= steps // 2)
    assert sorted(run.references) == sorted(["final", f"step-{half}"])
    a = run.analysis
    assert a["critic_loss"]["of"] == "v" and a["critic_loss"]["targets"] == "returns"
    assert a["critic_loss"]["coefficient"] == model.vf_coef
    discrete = "cartpole" in name
    assert a["networks"]["actor"]["head"]["kind"] == ("categorical" if discrete else "gaussian")
    assert a["action"].get("discrete") == (2 if discrete else None)
    if cls is PPO:
        assert a["actor_loss"] == {"kind": "clipped-surrogate", "clip_range": model.clip_range(0.0),
                                   "normalize_advantage": True, "ent_coef": 0.01}
        assert a["critic_loss"].get("value_clip") == ({"range": 0.2, "pessimistic": False} if "clip_range_vf" in kw else None)
    else:
        assert a["actor_loss"]["kind"] == "policy-gradient" and a["actor_loss"]["ent_coef"] == 0.01
    # the last snapshot is the saved model's weights, exactly
    policy = model.policy
    assert np.array_equal(run.snapshots["critic"][-1], vec(critic_params(policy)))
    assert np.array_equal(run.snapshots["actor"][-1], vec(actor_params(policy)))
    # the rollout's snapshot, loaded into SB3's policy, gives the buffer's values and log-probs
    b = run.references["final"]
    k = rollout_index(run)
    assert k == len(run.step) - 2
    load(critic_params(policy), run.snapshots["critic"][k])
    load(actor_params(policy), run.snapshots["actor"][k])
    v, logp, _ = evaluate(model, b)
    np.testing.assert_allclose(v.numpy(), b["old_values"], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(logp.numpy(), b["old_log_probs"], rtol=1e-5, atol=1e-5)
    # GAE(λ) recomputed from the buffer's rewards and starts and the snapshot's V(s′)
    with th.no_grad():
        v_next = policy.predict_values(f32(b["next_states"])).flatten().double().numpy()
    r, starts, vals = b["rewards"], b["episode_starts"], b["old_values"].astype(np.float64)
    # an episode ends where the next sample starts one; the batch cannot tell a truncation at its
    # very last step, which these runs do not have (Pendulum truncates at multiples of 200)
    ended = np.append(starts[1:], b["dones"][-1])
    nxt_v = np.append(vals[1:], v_next[-1])
    adv, gae = np.zeros(len(r)), 0.0
    for t in reversed(range(len(r))):
        delta = r[t] + model.gamma * nxt_v[t] * (1 - ended[t]) - vals[t]
        gae = delta + model.gamma * model.gae_lambda * (1 - ended[t]) * gae
        adv[t] = gae
    np.testing.assert_allclose(b["advantages"], adv, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(b["returns"], b["advantages"] + b["old_values"], rtol=1e-6, atol=1e-5)
    # the one-step targets: r + γV(s′) within an episode; at its end the buffer's reward alone
    # (0 after a terminal state; SB3 put γV(s′) into a truncated step's reward)
    y = r + model.gamma * (1 - ended) * v_next
    np.testing.assert_allclose(b["td_targets"], y, rtol=1e-5, atol=1e-5)
    assert np.array_equal(b["next_actions"], b["actions"])
    if "pendulum" in name:
        # Pendulum never terminates: every episode end is a truncation
        assert b["dones"].sum() == 0 and starts[1:].sum() >= 1
    # the step log: the TD residual of the current value net, SB3's logged losses after an update
    assert len(run.steps["step"]) == steps and np.isfinite(run.steps["td_error"]).all()
    assert np.isnan(run.steps["critic_loss"][:n_steps]).all() and np.isfinite(run.steps["critic_loss"][-1])


def test_a_dqn_run_reads_and_its_targets_are_dqns(dqn):
    d, _ = dqn
    model = DQN.load(d / "model.zip", device="cpu")
    run = rlscape.load_run(d / "run")
    assert run.status == "complete" and run.manifest["algorithm"] == "sb3:DQN"
    a = run.analysis
    assert a["critic_loss"] == {"critics": ["critic"], "coefficient": 1.0, "targets": "td_targets",
                                "of": "q-discrete", "form": "huber"}
    assert a["actor_loss"] == {"kind": "none"} and a["networks"]["actor"]["head"] == {"kind": "greedy"}
    assert list(run.step) == list(range(0, 1501, 250))
    q = list(model.q_net.q_net.parameters())
    assert np.array_equal(run.snapshots["critic"][-1], vec(q))
    assert np.array_equal(run.snapshots["actor"][-1], vec(q))
    assert np.array_equal(run.snapshots["critic_target"][-1], vec(model.q_net_target.q_net.parameters()))
    # DQN.train()'s target, from the saved target network
    b = run.references["final"]
    with th.no_grad():
        next_q, _ = model.q_net_target(f32(b["next_states"])).max(dim=1)
        y = f32(b["rewards"]) + (1 - f32(b["dones"])) * model.gamma * next_q
    np.testing.assert_allclose(b["td_targets"], y.numpy(), rtol=1e-6, atol=1e-6)
    assert set(np.unique(b["actions"])) <= {0.0, 1.0} and b["actions"].shape == (128, 1)
    assert np.isfinite(run.steps["critic_loss"][-1]) and np.isnan(run.steps["critic_loss"][:200]).all()


# ---- the losses SB3 computes ----------------------------------------------------------------------


def sb3_value_loss(model, b):
    """vf_coef · SB3's value loss (train()'s lines) on the whole batch, with the policy's weights."""
    values, _, _ = evaluate(model, b)
    old, returns = f32(b["old_values"]), f32(b["returns"])
    clip_vf = getattr(model, "clip_range_vf", None)
    if clip_vf is None:
        pred = values
    else:
        r = clip_vf(0.0)
        pred = old + th.clamp(values - old, -r, r)
    return float(model.vf_coef * F.mse_loss(returns, pred))


def sb3_policy_loss(model, b):
    """SB3's policy loss + ent_coef · entropy loss (PPO's or A2C's train()) on the whole batch."""
    _, log_prob, entropy = evaluate(model, b)
    adv = f32(b["advantages"])
    if model.normalize_advantage:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    if isinstance(model, PPO):
        clip = model.clip_range(0.0)
        ratio = th.exp(log_prob - f32(b["old_log_probs"]))
        policy_loss = -th.min(adv * ratio, adv * th.clamp(ratio, 1 - clip, 1 + clip)).mean()
    else:
        policy_loss = -(adv * log_prob).mean()
    return float(policy_loss + model.ent_coef * -th.mean(entropy))


def read_landscape(out):
    t = load_file(str(out / "landscape.safetensors"))
    j = json.load(open(out / "landscape.json"))
    return t, j


def off_centre(t, j):
    i, k = OFF
    w = t["center"] + j["alpha"][i] * t["delta"] + j["beta"][k] * t["eta"]
    return w, float(t["loss"][i, k])


def close(got, want, rtol=1e-5, atol=1e-7):
    assert abs(got - want) <= rtol * abs(want) + atol, (got, want)


@landscape_test
def test_the_value_landscape_is_sb3s_value_loss(onpolicy, tmp_path):
    name, d, model = onpolicy
    run = rlscape.load_run(d / "run")
    b = run.references["final"]
    k = rollout_index(run)
    land = rlscape.landscape(d / "run", out=tmp_path / "v", net="critic", grid=GRID)
    assert land.json["perturbed"] == ["critic"]
    assert np.array_equal(land.center, run.snapshots["critic"][k].astype(np.float64))
    load(critic_params(model.policy), run.snapshots["critic"][k])
    load(actor_params(model.policy), run.snapshots["actor"][k])
    c = GRID // 2
    close(land.loss_at_reference, sb3_value_loss(model, b))
    assert land.loss[c, c] == land.loss_at_reference
    t, j = read_landscape(tmp_path / "v")
    w, got = off_centre(t, j)
    load(critic_params(model.policy), w)
    close(got, sb3_value_loss(model, b))


@landscape_test
def test_the_policy_landscape_is_sb3s_policy_loss(onpolicy, tmp_path):
    name, d, model = onpolicy
    run = rlscape.load_run(d / "run")
    b = run.references["final"]
    k = rollout_index(run)
    load(critic_params(model.policy), run.snapshots["critic"][k])
    load(actor_params(model.policy), run.snapshots["actor"][k])
    # at the rollout's weights the ratio is 1
    _, log_prob, _ = evaluate(model, b)
    np.testing.assert_allclose(th.exp(log_prob - f32(b["old_log_probs"])).numpy(), 1.0, atol=1e-5)
    land = rlscape.landscape(d / "run", out=tmp_path / "pi", net="actor", grid=GRID)
    assert land.json["perturbed"] == ["actor"]
    close(land.loss_at_reference, sb3_policy_loss(model, b), atol=1e-6)
    t, j = read_landscape(tmp_path / "pi")
    w, got = off_centre(t, j)
    load(actor_params(model.policy), w)
    close(got, sb3_policy_loss(model, b), atol=1e-6)


def distribution(model, states, w):
    """π_w(·|s) of SB3's policy with the actor weights w."""
    load(actor_params(model.policy), w)
    with th.no_grad():
        dist = model.policy.get_distribution(f32(states)).distribution
    return dist


def kl(p, q):
    d = kl_divergence(p, q)
    return d.sum(-1) if isinstance(p, Normal) else d


@landscape_test
def test_the_trust_region_grids_are_the_closed_form_kl_and_clip_fraction(onpolicy, tmp_path):
    name, d, model = onpolicy
    run = rlscape.load_run(d / "run")
    b = run.references["final"]
    rlscape.landscape(d / "run", out=tmp_path / "pi", net="actor", grid=GRID)
    t, j = read_landscape(tmp_path / "pi")
    tr = j["trust_region"]
    kl_grid = np.asarray(tr["kl"], dtype=np.float64)
    assert kl_grid.shape == (GRID, GRID)
    c = GRID // 2
    assert kl_grid[c, c] == 0
    ref = distribution(model, b["states"], t["center"])
    w, _ = off_centre(t, j)
    pw = distribution(model, b["states"], w)
    want_kl = float(kl(ref, pw).mean())
    i, k = OFF
    close(kl_grid[i, k], want_kl, rtol=1e-4, atol=1e-7)
    if not isinstance(model, PPO):
        # A2C has no clip range: its trust region is the KL alone
        assert "clip_fraction" not in tr and "clip_range" not in tr, tr.keys()
        return
    clip = model.clip_range(0.0)
    assert tr["clip_range"] == clip
    cf_grid = np.asarray(tr["clip_fraction"])
    assert cf_grid.shape == (GRID, GRID) and cf_grid[c, c] == 0
    actions = f32(b["actions"])
    log_prob = pw.log_prob(actions.long().flatten() if isinstance(pw, Categorical) else actions)
    log_prob = log_prob.sum(-1) if isinstance(pw, Normal) else log_prob
    ratio = th.exp(log_prob - f32(b["old_log_probs"]))
    want_cf = float((th.abs(ratio - 1) > clip).float().mean())
    assert abs(cf_grid[i, k] - want_cf) <= 1.5 / len(ratio), (cf_grid[i, k], want_cf)


@landscape_test
def test_the_dqn_landscape_is_its_huber_td_loss(dqn, tmp_path):
    d, _ = dqn
    model = DQN.load(d / "model.zip", device="cpu")
    run = rlscape.load_run(d / "run")
    b = run.references["final"]
    with th.no_grad():
        next_q, _ = model.q_net_target(f32(b["next_states"])).max(dim=1)
        y = (f32(b["rewards"]) + (1 - f32(b["dones"])) * model.gamma * next_q).reshape(-1, 1)

    def huber():
        with th.no_grad():
            q = th.gather(model.q_net(f32(b["states"])), dim=1, index=f32(b["actions"]).long())
            return float(F.smooth_l1_loss(q, y))

    land = rlscape.landscape(d / "run", out=tmp_path / "q", net="critic", grid=GRID)
    close(land.loss_at_reference, huber())
    # a greedy policy has no loss of its own: said, naming the critic's landscape
    with pytest.raises(ValueError, match=r"no loss of its own.*the critic's"):
        rlscape.landscape(d / "run", out=tmp_path / "qa", net="actor", grid=GRID)
    t, j = read_landscape(tmp_path / "q")
    w, got = off_centre(t, j)
    load(list(model.q_net.q_net.parameters()), w)
    close(got, huber())


# ---- refusals -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make, error",
    [
        (lambda: PPO("MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=64, use_sde=True, device="cpu"),
         (ValueError, r"records PPO without gSDE \(use_sde=False\)")),
        (lambda: A2C("MlpPolicy", make_vec_env("CartPole-v1", n_envs=2), n_steps=8, device="cpu"),
         (ValueError, r"one environment \(n_envs = 1\); this model has 2")),
        (lambda: PPO("MlpPolicy", "FrozenLake-v1", n_steps=64, batch_size=64, device="cpu"),
         (TypeError, "records flat Box observations")),
        (lambda: DQN("MlpPolicy", "FrozenLake-v1", device="cpu"),
         (TypeError, "records flat Box observations")),
    ],
)
def test_what_the_callback_cannot_record_gets_one_error(make, error, tmp_path):
    model = make()
    with pytest.raises(error[0], match=error[1]):
        model.learn(64, callback=RlscapeCallback(tmp_path / "run"))
    assert not (tmp_path / "run").exists()


# ---- a CleanRL-style PPO loop recorded through Recorder ------------------------------------------

NUM_STEPS, ITERS, EPOCHS, MINIBATCHES = 256, 3, 2, 4
GAMMA, LAMBDA, CLIP, ENT, VF = 0.99, 0.95, 0.2, 0.01, 0.5


def layer_init(layer, std=np.sqrt(2), bias_const=0.0):
    th.nn.init.orthogonal_(layer.weight, std)
    th.nn.init.constant_(layer.bias, bias_const)
    return layer


class Agent(nn.Module):
    """CleanRL's ppo_continuous_action.py Agent."""

    def __init__(self, n, m):
        super().__init__()
        self.critic = nn.Sequential(
            layer_init(nn.Linear(n, 64)), nn.Tanh(), layer_init(nn.Linear(64, 64)), nn.Tanh(),
            layer_init(nn.Linear(64, 1), std=1.0),
        )
        self.actor_mean = nn.Sequential(
            layer_init(nn.Linear(n, 64)), nn.Tanh(), layer_init(nn.Linear(64, 64)), nn.Tanh(),
            layer_init(nn.Linear(64, m), std=0.01),
        )
        self.actor_logstd = nn.Parameter(th.zeros(1, m))

    def get_value(self, x):
        return self.critic(x)

    def get_action_and_value(self, x, action=None):
        action_mean = self.actor_mean(x)
        action_std = th.exp(self.actor_logstd.expand_as(action_mean))
        probs = Normal(action_mean, action_std)
        if action is None:
            action = probs.sample()
        return action, probs.log_prob(action).sum(1), probs.entropy().sum(1), self.critic(x)


def cleanrl_losses(agent, b):
    """CleanRL's pg_loss − ent_coef·entropy and 0.5·vf_coef·max(unclipped, clipped) on the whole
    batch (its minibatch lines with the whole batch as the minibatch), split in two."""
    with th.no_grad():
        _, newlogprob, entropy, newvalue = agent.get_action_and_value(b["obs"], b["actions"])
        ratio = (newlogprob - b["logprobs"]).exp()
        adv = (b["advantages"] - b["advantages"].mean()) / (b["advantages"].std() + 1e-8)
        pg_loss = th.max(-adv * ratio, -adv * th.clamp(ratio, 1 - CLIP, 1 + CLIP)).mean()
        newvalue = newvalue.view(-1)
        v_unclipped = (newvalue - b["returns"]) ** 2
        v_clipped = b["values"] + th.clamp(newvalue - b["values"], -CLIP, CLIP)
        v_loss = 0.5 * th.max(v_unclipped, (v_clipped - b["returns"]) ** 2).mean()
        return float(pg_loss - ENT * entropy.mean()), float(VF * v_loss)


@pytest.fixture(scope="module")
def cleanrl(tmp_path_factory):
    d = tmp_path_factory.mktemp("cleanrl-ppo")
    th.manual_seed(0)
    env = gym.make("Pendulum-v1")
    n, m = env.observation_space.shape[0], env.action_space.shape[0]
    agent = Agent(n, m)
    opt = th.optim.Adam(agent.parameters(), lr=3e-4, eps=1e-5)
    rec = rlscape.Recorder(
        d / "run",
        agent.critic,
        rlscape.spec_from_module(agent.actor_mean, head="gaussian"),
        GAMMA,
        action_low=env.action_space.low,
        action_high=env.action_space.high,
        critic_loss={"critics": ["critic"], "coefficient": 0.5 * VF, "targets": "returns", "of": "v",
                     "value_clip": {"range": CLIP, "pessimistic": True}},
        actor_loss={"kind": "clipped-surrogate", "clip_range": CLIP, "normalize_advantage": True, "ent_coef": ENT},
        environment="gymnasium:Pendulum-v1",
        algorithm="cleanrl-ppo",
        seed=0,
    )

    def snapshot(step):
        rec.snapshot(step, critic=agent.critic, actor=(agent.actor_mean, agent.actor_logstd))

    snapshot(0)
    obs, _ = env.reset(seed=0)
    next_obs, next_done = th.as_tensor(obs, dtype=th.float32), 0.0
    step, ep_ret, ep_len = 0, 0.0, 0
    for it in range(ITERS):
        buf = {k: th.zeros(NUM_STEPS, *s) for k, s in [("obs", (n,)), ("actions", (m,)), ("logprobs", ()),
                                                        ("rewards", ()), ("dones", ()), ("values", ()),
                                                        ("next", (n,)), ("term", ())]}
        for t in range(NUM_STEPS):
            step += 1
            buf["obs"][t], buf["dones"][t] = next_obs, next_done
            with th.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_obs[None])
            buf["values"][t], buf["actions"][t], buf["logprobs"][t] = value.flatten()[0], action[0], logprob[0]
            applied = np.clip(action[0].numpy(), env.action_space.low, env.action_space.high)  # ClipAction
            o, reward, term, trunc, _ = env.step(applied)
            buf["rewards"][t], buf["next"][t], buf["term"][t] = float(reward), th.as_tensor(o), float(term)
            rec.log_step(step, reward, applied)
            ep_ret, ep_len = ep_ret + reward, ep_len + 1
            next_done = float(term or trunc)
            if term or trunc:
                rec.log_episode(ep_len, ep_ret, failed=term)
                o, _ = env.reset()
                ep_ret, ep_len = 0.0, 0
            next_obs = th.as_tensor(o, dtype=th.float32)
        with th.no_grad():  # CleanRL's GAE
            next_value = agent.get_value(next_obs[None]).reshape(1)
            adv = th.zeros(NUM_STEPS)
            lastgaelam = 0
            for t in reversed(range(NUM_STEPS)):
                if t == NUM_STEPS - 1:
                    nextnonterminal, nextvalues = 1.0 - next_done, next_value
                else:
                    nextnonterminal, nextvalues = 1.0 - buf["dones"][t + 1], buf["values"][t + 1]
                delta = buf["rewards"][t] + GAMMA * nextvalues * nextnonterminal - buf["values"][t]
                adv[t] = lastgaelam = delta + GAMMA * LAMBDA * nextnonterminal * lastgaelam
            buf["advantages"], buf["returns"] = adv, adv + buf["values"]
            v_next = agent.get_value(buf["next"]).reshape(-1)
        snapshot(step)  # the rollout's weights, before the update
        if it == ITERS - 1:
            final = {k: v.clone() for k, v in buf.items()}
            rec.reference("final", buf["obs"], buf["actions"], buf["rewards"], buf["next"], buf["term"],
                          buf["rewards"] + GAMMA * (1 - buf["term"]) * v_next, step=step,
                          old_values=buf["values"], old_log_probs=buf["logprobs"], advantages=buf["advantages"],
                          returns=buf["returns"], episode_starts=buf["dones"])
            center = {k: copy_state(v) for k, v in (("critic", agent.critic), ("actor_mean", agent.actor_mean))}
            center["actor_logstd"] = agent.actor_logstd.detach().clone()
        inds = np.arange(NUM_STEPS)
        mb = NUM_STEPS // MINIBATCHES
        for _ in range(EPOCHS):
            np.random.default_rng(it).shuffle(inds)
            for start in range(0, NUM_STEPS, mb):
                i = inds[start:start + mb]
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(buf["obs"][i], buf["actions"][i])
                ratio = (newlogprob - buf["logprobs"][i]).exp()
                a = buf["advantages"][i]
                a = (a - a.mean()) / (a.std() + 1e-8)
                pg_loss = th.max(-a * ratio, -a * th.clamp(ratio, 1 - CLIP, 1 + CLIP)).mean()
                newvalue = newvalue.view(-1)
                v_clipped = buf["values"][i] + th.clamp(newvalue - buf["values"][i], -CLIP, CLIP)
                v_loss = 0.5 * th.max((newvalue - buf["returns"][i]) ** 2, (v_clipped - buf["returns"][i]) ** 2).mean()
                loss = pg_loss - ENT * entropy.mean() + v_loss * VF
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
                opt.step()
        snapshot(step)  # the update's weights
    assert rec.close() == "complete"
    agent.load_state_dict({**{f"critic.{k}": v for k, v in center["critic"].items()},
                           **{f"actor_mean.{k}": v for k, v in center["actor_mean"].items()},
                           "actor_logstd": center["actor_logstd"]})
    final = {k: final[k] for k in ("obs", "actions", "logprobs", "values", "advantages", "returns")}
    return d / "run", agent, final


def copy_state(module):
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def load_agent(agent, w, net):
    if net == "critic":
        load(list(agent.critic.parameters()), w)
    else:
        load(list(agent.actor_mean.parameters()) + [agent.actor_logstd], w)


def test_a_cleanrl_ppo_loop_recorded_reads_as_its_networks(cleanrl):
    run_dir, agent, b = cleanrl
    run = rlscape.load_run(run_dir)
    assert run.status == "complete" and list(run.step) == [0] + [t for t in (256, 512, 768) for _ in (0, 1)]
    a = run.analysis
    assert a["networks"]["actor"]["head"] == {"kind": "gaussian"} and a["networks"]["critic"]["layers"] == [3, 64, 64, 1]
    assert a["action"]["scale"] == [1.0] and a["action"]["offset"] == [0.0]
    # the rollout's snapshot is the agent's weights then (log-std after the mean's MLP)
    k = rollout_index(run)
    assert np.array_equal(run.snapshots["critic"][k], vec(agent.critic.parameters()))
    assert np.array_equal(run.snapshots["actor"][k], vec(list(agent.actor_mean.parameters()) + [agent.actor_logstd]))
    r = run.references["final"]
    np.testing.assert_array_equal(r["old_log_probs"], b["logprobs"].numpy())


@landscape_test
def test_a_cleanrl_ppo_loops_landscapes_are_its_own_losses(cleanrl, tmp_path):
    run_dir, agent, b = cleanrl
    pg, v = cleanrl_losses(agent, b)
    for net, want, which in (("critic", v, 1), ("actor", pg, 0)):
        land = rlscape.landscape(run_dir, out=tmp_path / net, net=net, grid=GRID)
        close(land.loss_at_reference, want, atol=1e-6)
        t, j = read_landscape(tmp_path / net)
        w, got = off_centre(t, j)
        saved = copy_state(agent)
        load_agent(agent, w, net)
        close(got, cleanrl_losses(agent, b)[which], atol=1e-6)
        agent.load_state_dict(saved)
    tr = j["trust_region"]
    c = GRID // 2
    assert tr["kl"][c][c] == 0 and tr["clip_fraction"][c][c] == 0 and tr["clip_range"] == CLIP
    with th.no_grad():
        ref = Normal(agent.actor_mean(b["obs"]), agent.actor_logstd.exp().expand(len(b["obs"]), -1))
        load_agent(agent, w, "actor")
        mean = agent.actor_mean(b["obs"])
        pw = Normal(mean, agent.actor_logstd.exp().expand_as(mean))
        ratio = th.exp(pw.log_prob(b["actions"]).sum(1) - b["logprobs"])
    agent.load_state_dict(saved)
    i, k = OFF
    close(tr["kl"][i][k], float(kl_divergence(ref, pw).sum(-1).mean()), rtol=1e-4, atol=1e-7)
    assert abs(tr["clip_fraction"][i][k] - float((th.abs(ratio - 1) > CLIP).float().mean())) <= 1.5 / len(ratio)


def test_the_recorder_refuses_half_a_rollout_and_a_policy_without_its_loss(tmp_path):
    critic = nn.Sequential(nn.Linear(3, 8), nn.Tanh(), nn.Linear(8, 1))
    mean = nn.Sequential(nn.Linear(3, 8), nn.Tanh(), nn.Linear(8, 1))
    v = {"critics": ["critic"], "coefficient": 0.5, "targets": "returns", "of": "v"}
    with pytest.raises(ValueError, match="a gaussian actor's loss is on-policy; give actor_loss"):
        rlscape.Recorder(tmp_path / "a", critic, rlscape.spec_from_module(mean, head="gaussian"), 0.99,
                         action_low=-2, action_high=2, critic_loss=v)
    logits = nn.Sequential(nn.Linear(3, 8), nn.Tanh(), nn.Linear(8, 4))
    pg = {"kind": "policy-gradient", "normalize_advantage": False, "ent_coef": 0.0}
    with pytest.raises(ValueError, match=r"acts in Discrete\(4\); leave it out \(it is 3\)"):
        rlscape.Recorder(tmp_path / "b", critic, rlscape.spec_from_module(logits, head="categorical"), 0.99,
                         action_high=1, critic_loss=v, actor_loss=pg)
    rec = rlscape.Recorder(tmp_path / "c", critic, rlscape.spec_from_module(logits, head="categorical"), 0.99,
                           critic_loss=v, actor_loss=pg)
    assert rec.analysis["action"] == {"low": [0.0], "high": [3.0], "scale": [1.0], "offset": [0.0], "discrete": 4}
    rec.snapshot(0, critic=critic, actor=logits)
    z, s = np.zeros(5), np.zeros((5, 3))
    with pytest.raises(ValueError, match="lacks old_log_probs, advantages, returns, episode_starts"):
        rec.reference("final", s, np.arange(5) % 4, z, s, z, z, step=0, old_values=z)
    rec.reference("final", s, np.arange(5) % 4, z, s, z, z, step=0, old_values=z, old_log_probs=z,
                  advantages=z, returns=z, episode_starts=z)
    rec.close()
    assert rlscape.load_run(tmp_path / "c").references["final"]["actions"].tolist() == [[0], [1], [2], [3], [0]]


# ---- every analysis reads an on-policy run ------------------------------------------------------


def cli(*args):
    from test_runs import rlscape_bin
    import subprocess

    r = subprocess.run([rlscape_bin(), *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, (args, r.stderr)
    return r


@pytest.mark.parametrize("onpolicy", ["ppo-pendulum", "ppo-cartpole"], indirect=True)
def test_every_analysis_reads_an_on_policy_run(onpolicy, tmp_path):
    """The command line's analyses on SB3 PPO runs (Gaussian and categorical): both landscapes
    with the trust region's maps, both Hessians (the value loss's whole spectrum against the
    policy's; test_both_hessians_are_torchs checks their values), the plasticity metrics, the views, and the report in a browser with
    its trust-region row drawn. No analysis asks which algorithm wrote the run."""
    _, d, _ = onpolicy
    run = d / "run"
    for net in ("critic", "actor"):
        cli("landscape", run, "--out", tmp_path / net, "--net", net, "--grid", "9")
    assert (tmp_path / "actor" / "trust_kl.png").exists()
    assert (tmp_path / "actor" / "trust_clip_fraction.png").exists()
    cli("hessian", run, "--out", tmp_path / "ha", "--net", "actor", "--top", "3", "--bottom", "1")
    assert np.isfinite(json.load(open(tmp_path / "ha" / "hessian.json"))["top"]).all()
    cli("geometry", run, "--out", tmp_path / "g")
    g = json.load(open(tmp_path / "g" / "geometry.json"))
    n = len(rlscape.load_run(run).step)
    assert len(g["critic"]) == n and len(g["actor"]) == n
    cli("views", run, "--out", tmp_path / "v")
    views = json.load(open(tmp_path / "v" / "views.json"))
    assert views["td"], "the TD residual over training"
    cli("report", run, "--out", tmp_path / "rep", "--grid", "9")
    from test_report import page_state

    attr, dom = page_state(tmp_path / "rep" / "report.html", tmp_path / "profile")
    assert attr["done"] == "1" and attr["errors"] == "[]", attr
    assert "Trust region on the policy loss" in dom


def test_every_analysis_reads_a_dqn_run(dqn, tmp_path):
    d, _ = dqn
    run = d / "run"
    cli("landscape", run, "--out", tmp_path / "q", "--net", "critic", "--grid", "9")
    cli("hessian", run, "--out", tmp_path / "h", "--net", "critic", "--method", "exact")
    cli("geometry", run, "--out", tmp_path / "g")
    cli("views", run, "--out", tmp_path / "v")
    from test_runs import rlscape_bin
    import subprocess

    r = subprocess.run([rlscape_bin(), "landscape", str(run), "--out", str(tmp_path / "a"), "--net", "actor"],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "no loss of its own" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "a").exists()


class _Calls(nn.Module):
    """Calls ``fn(policy)`` as its forward, so torch.func.functional_call can swap the policy's
    parameters for differentiable slices of one vector while SB3's own methods run."""

    def __init__(self, policy, fn):
        super().__init__()
        self.policy, self.fn = policy, fn

    def forward(self):
        return self.fn(self.policy)


def _as_function(policy, params, fn):
    """w ↦ fn(policy with ``params(policy)`` = w, in nn.Linear order), differentiable in w."""
    names = {id(p): "policy." + n for n, p in policy.named_parameters()}
    call = _Calls(policy, fn)

    def f(w):
        at, swap = 0, {}
        for p in params(policy):
            swap[names[id(p)]] = w[at:at + p.numel()].reshape(p.shape)
            at += p.numel()
        return th.func.functional_call(call, swap, ())

    return f


def test_both_hessians_are_torchs(tmp_path):
    """A PPO small enough for the whole Hessian (value net 3-8-1, policy 3-8-1 + log-std): the
    spectrum `rlscape hessian --method exact` reports of the value loss and of the policy loss
    (clipped surrogate with entropy) against torch.autograd.functional.hessian of SB3's own loss
    lines through SB3's own networks, in float64, at the rollout's snapshot."""
    model = PPO("MlpPolicy", "Pendulum-v1", seed=1, device="cpu", n_steps=256, batch_size=64, n_epochs=2,
                ent_coef=0.01, policy_kwargs=dict(net_arch=dict(pi=[8], vf=[8])))
    d = tmp_path / "run"
    model.learn(512, callback=RlscapeCallback(d, seed=3))
    run = rlscape.load_run(d)
    b = run.references["final"]
    k = rollout_index(run)
    pol = model.policy.double()
    f64 = lambda a: th.as_tensor(np.asarray(a), dtype=th.float64)
    states, actions = f64(b["states"]), f64(b["actions"])
    adv = f64(b["advantages"])
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    clip = model.clip_range(0.0)

    # evaluate_actions and predict_values after their features extractor (a flatten that
    # casts to float32): SB3's own modules and distribution, in float64
    def value_loss(p):
        values = p.value_net(p.mlp_extractor.forward_critic(states)).flatten()
        return model.vf_coef * F.mse_loss(f64(b["returns"]), values)

    def policy_loss(p):
        mean = p.action_net(p.mlp_extractor.forward_actor(states))
        dist = p.action_dist.proba_distribution(mean, p.log_std)
        log_prob, entropy = dist.log_prob(actions), dist.entropy()
        ratio = th.exp(log_prob - f64(b["old_log_probs"]))
        surrogate = -th.min(adv * ratio, adv * th.clamp(ratio, 1 - clip, 1 + clip)).mean()
        return surrogate + model.ent_coef * -th.mean(entropy)

    for net, loss, params in (("critic", value_loss, critic_params), ("actor", policy_loss, actor_params)):
        cli("hessian", d, "--out", tmp_path / net, "--net", net, "--method", "exact")
        got = np.asarray(json.load(open(tmp_path / net / "hessian.json"))["spectrum"])
        h = th.autograd.functional.hessian(_as_function(pol, params, loss), f64(run.snapshots[net][k]))
        want = np.sort(np.linalg.eigvalsh(h.numpy()))[::-1]
        assert got.shape == want.shape, (net, got.shape, want.shape)
        np.testing.assert_allclose(got, want, atol=1e-6 * np.abs(want).max(), err_msg=net)
