"""Stable-Baselines3's own SAC and TD3, trained on Gymnasium's Pendulum-v1 and recorded by
RlscapeCallback, analysed by rlscape: at the reference the critic match loss is SB3's critic
loss, computed here from the same batch with the critic loaded from ``model.save``; elsewhere on
the plane it is a PyTorch recomputation of the same loss; the actor loss likewise."""

import copy

import numpy as np
import pytest
import torch as th
import torch.nn.functional as F
from stable_baselines3 import DDPG, SAC, TD3
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy

import rlscape
from rlscape.sb3 import RlscapeCallback

STEPS = 3000


def train(cls, d, steps=STEPS, **kw):
    model = cls("MlpPolicy", "Pendulum-v1", seed=0, device="cpu", learning_starts=200, **kw)
    cb = RlscapeCallback(d / "run", snapshot_every=250, reference_steps=[1500], reference_size=64, seed=3)
    model.learn(steps, callback=cb)
    model.save(d / "model.zip")
    return cls.load(d / "model.zip", device="cpu")


@pytest.fixture(scope="module")
def sac(tmp_path_factory):
    d = tmp_path_factory.mktemp("sac")
    return d, train(SAC, d)


@pytest.fixture(scope="module")
def td3(tmp_path_factory):
    d = tmp_path_factory.mktemp("td3")
    return d, train(TD3, d)


@pytest.fixture(scope="module")
def ddpg(tmp_path_factory):
    d = tmp_path_factory.mktemp("ddpg")
    return d, train(DDPG, d, steps=1500)


def f32(a):
    return th.as_tensor(np.asarray(a), dtype=th.float32)


def batch(run, label="final"):
    b = run.references[label]
    return {k: f32(v) for k, v in b.items() if k not in ("step", "episode")}


def sac_targets(model, b):
    """SB3's SAC.train() target, its lines one by one, with the batch's recorded draws ε′."""
    with th.no_grad():
        mean, log_std, _ = model.actor.get_action_dist_params(b["next_states"])
        gaussian = mean + log_std.exp() * b["next_noise"]  # Normal.rsample: loc + ε·scale
        next_actions = th.tanh(gaussian)
        next_log_prob = model.actor.action_dist.proba_distribution(mean, log_std).log_prob(next_actions, gaussian)
        next_q = th.cat(model.critic_target(b["next_states"], next_actions), dim=1)
        next_q, _ = th.min(next_q, dim=1, keepdim=True)
        ent_coef = th.exp(model.log_ent_coef.detach())
        next_q = next_q - ent_coef * next_log_prob.reshape(-1, 1)
        r, d = b["rewards"].reshape(-1, 1), b["dones"].reshape(-1, 1)
        return r + (1 - d) * model.gamma * next_q


def td3_targets(model, b):
    """SB3's TD3.train() target with the batch's recorded draws ε′ (noise = clamp(σ·ε′, ±c));
    DDPG's too, which SB3 runs as TD3 with its target noise clipped to ±0 and one critic."""
    with th.no_grad():
        noise = (b["next_noise"] * model.target_policy_noise).clamp(-model.target_noise_clip, model.target_noise_clip)
        next_actions = (model.actor_target(b["next_states"]) + noise).clamp(-1, 1)
        next_q = th.cat(model.critic_target(b["next_states"], next_actions), dim=1)
        next_q, _ = th.min(next_q, dim=1, keepdim=True)
        r, d = b["rewards"].reshape(-1, 1), b["dones"].reshape(-1, 1)
        return r + (1 - d) * model.gamma * next_q


def check_critic(model, d, targets, coefficient):
    """The critic match loss against SB3's critic loss at the reference and against PyTorch at
    six other grid points: in float64 to 1e-10 (``precision="f64"``), and in the run's float32
    to 1e-5 — there each side rounds Q to float32 in its own summation order, and the squared
    errors (Q − y)² amplify that by |Q|/|Q − y|, about 100 here."""
    run = rlscape.load_run(d / "run")
    b = batch(run)
    y = targets(model, b)
    # the callback stored the targets SB3's train() computes
    np.testing.assert_allclose(run.references["final"]["td_targets"], y.double().numpy().reshape(-1), rtol=1e-6, atol=1e-6)
    y64 = th.as_tensor(run.references["final"]["td_targets"], dtype=th.float64).reshape(-1, 1)
    x = {k: th.as_tensor(run.references["final"][k], dtype=th.float64) for k in ("states", "actions")}
    nets = list(model.critic.q_networks)
    p = sum(t.numel() for t in nets[0].parameters())
    for precision, dtype, rtol in (("f64", th.float64, 1e-10), ("run", th.float32, 1e-5)):
        land = rlscape.landscape(d / "run", grid=15, precision=precision)
        assert land.json["perturbed"] == ["critic", "critic2"][: len(nets)] and land.center.size == len(nets) * p
        c = len(land.alpha) // 2
        assert land.loss[c, c] == land.loss_at_reference
        critic = copy.deepcopy(model.critic).to(dtype)
        with th.no_grad():
            current_q = critic(x["states"].to(dtype), x["actions"].to(dtype))
            sb3_loss = coefficient * sum(F.mse_loss(q, y64.to(dtype)) for q in current_q)
        got = land.loss_at_reference
        assert abs(got - float(sb3_loss)) <= rtol * float(sb3_loss), (precision, got, float(sb3_loss))
        # off the centre: the same loss, the perturbed weights loaded into SB3's own networks
        inp = th.cat([x["states"], x["actions"]], dim=1).to(dtype)
        n = len(land.alpha)
        for i, j in [(0, 0), (n - 1, n - 1), (0, n - 1), (n // 3, 2 * n // 3), (n - 2, 1), (c, c // 2)]:
            w = land.weights(i, j)
            total = 0.0
            for k in range(len(nets)):
                net = critic.q_networks[k]
                with th.no_grad():
                    th.nn.utils.vector_to_parameters(th.as_tensor(w[k * p:(k + 1) * p], dtype=dtype), net.parameters())
                    total += float(((net(inp).double() - y64) ** 2).mean())
            want = coefficient * total
            assert abs(land.loss[i, j] - want) <= rtol * want, (precision, i, j, land.loss[i, j], want)
    return run, land


def test_sac_critic_match_loss_is_sb3s_critic_loss(sac):
    d, model = sac
    run, land = check_critic(model, d, sac_targets, 0.5)
    assert run.manifest["algorithm"] == "sb3:SAC" and run.manifest["environment"] == "gymnasium:Pendulum-v1"
    assert run.analysis["critic_loss"] == {"critics": ["critic", "critic2"], "coefficient": 0.5, "targets": "td_targets"}
    # snapshots at 0, every 250 steps, and the end; the temporal reference on the global plane
    assert list(run.step) == list(range(0, STEPS + 1, 250))
    mid = rlscape.landscape(d / "run", grid=9, reference="step-1500")
    assert mid.json["reference_snapshot"] == 6 and mid.json["explained_variance"] == rlscape.landscape(d / "run", grid=9).json["explained_variance"]


def test_sac_actor_loss_is_sb3s_formula_on_the_recorded_draws(sac):
    d, model = sac
    run = rlscape.load_run(d / "run")
    b = batch(run)
    land = rlscape.landscape(d / "run", grid=9, net="actor")
    with th.no_grad():
        mean, log_std, _ = model.actor.get_action_dist_params(b["next_states"])
        gaussian = mean + log_std.exp() * b["next_noise"]
        a = th.tanh(gaussian)
        log_prob = model.actor.action_dist.proba_distribution(mean, log_std).log_prob(a, gaussian).reshape(-1, 1)
        min_q, _ = th.min(th.cat(model.critic(b["next_states"], a), dim=1), dim=1, keepdim=True)
        want = float((th.exp(model.log_ent_coef) * log_prob - min_q).mean())
    assert abs(land.loss_at_reference - want) <= 1e-5 * abs(want), (land.loss_at_reference, want)


def test_td3_critic_match_loss_is_sb3s_critic_loss(td3):
    d, model = td3
    run, _ = check_critic(model, d, td3_targets, 1.0)
    assert set(run.snapshots) == {"critic", "critic2", "critic_target", "critic2_target", "actor", "actor_target"}
    # TD3's actor loss −Q₁(s, π(s)) on the reference states
    b = batch(run)
    land = rlscape.landscape(d / "run", grid=9, net="actor")
    with th.no_grad():
        want = float(-model.critic.q1_forward(b["states"], model.actor(b["states"])).mean())
    assert abs(land.loss_at_reference - want) <= 1e-6 * abs(want), (land.loss_at_reference, want)
    v = rlscape.views(d / "run")
    assert v["performance"] is None
    assert v["skipped"] == ["J̃_H skipped: the run has no plant rlscape can step (gymnasium:Pendulum-v1)"]
    assert len(v["td_by_episode"]) == STEPS // 200 and v["td"]["nonfinite"] == 0


def test_ddpg_one_critic_match_loss_is_sb3s_critic_loss(ddpg):
    d, model = ddpg
    # SB3 runs DDPG as TD3 with its target noise clipped to ±0 and one critic
    assert model.target_noise_clip == 0.0 and len(model.critic.q_networks) == 1
    run, _ = check_critic(model, d, td3_targets, 1.0)
    assert run.manifest["algorithm"] == "sb3:DDPG"
    assert run.analysis["critic_loss"] == {"critics": ["critic"], "coefficient": 1.0, "targets": "td_targets"}
    assert set(run.snapshots) == {"critic", "critic_target", "actor", "actor_target"}


class VPG(OnPolicyAlgorithm):
    """An on-policy algorithm SB3 does not ship: the callback knows only those it does."""

    policy_aliases = {"MlpPolicy": ActorCriticPolicy}

    def train(self):
        pass


def test_other_models_get_one_error_naming_the_supported_ones(tmp_path):
    model = VPG("MlpPolicy", "Pendulum-v1", learning_rate=1e-3, n_steps=64, gamma=0.99, gae_lambda=1.0,
                ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, use_sde=False, sde_sample_freq=-1, device="cpu")
    with pytest.raises(TypeError, match="records SAC, TD3, DDPG, PPO, A2C and DQN; this model is VPG"):
        model.learn(64, callback=RlscapeCallback(tmp_path / "run"))
    assert not (tmp_path / "run").exists()
