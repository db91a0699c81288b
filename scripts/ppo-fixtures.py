"""Oracle values for PPO (tests/fixtures/oracles/ppo_*.safetensors) from Stable-Baselines3 itself,
without any of rlscape's code: its `ActorCriticPolicy` (orthogonal init, separate pi/vf MLPs with
tanh, a state-independent log-std, Adam with eps 1e-5), its `RolloutBuffer.
compute_returns_and_advantage` (GAE with last_values and dones) and its `PPO.train()` for the full
updates, run in float64 (`policy.double()`, the buffer's arrays replaced by float64 ones).

Run once with the project's venv (torch + SB3):

    ~/.cache/rlscape/venv/bin/python scripts/ppo-fixtures.py tests/fixtures/oracles

Writes
- ppo_losses.safetensors: fixed weights and a fixed rollout batch of R = 25 samples; the GAE of
  SB3's buffer from its rewards, values, episode starts, last value and done; the policy's log
  π(a|s), entropy and V(s); on the whole batch (advantages normalised), SB3's clipped surrogate,
  value loss without and with clip_range_vf, entropy loss and total loss (ent_coef 0.01, vf_coef
  0.5), each with its gradient w.r.t. every parameter (actor MLP, log_std, value MLP); the same
  on a one-sample minibatch (no normalisation, SB3's len > 1 rule).
- ppo_update.safetensors: ONE FULL UPDATE by SB3's `PPO.train()`: n_epochs = 3 over the R = 25
  samples in minibatches of 8 (8, 8, 8 and 1: the last one is not normalised), the permutation
  of each epoch given (np.random.permutation patched to hand them out), grad-norm clipping 0.5
  over all parameters jointly, Adam eps 1e-5, lr 3e-3 (large, so the clip of the ratio binds in
  the later epochs); the weights after it and SB3's logged losses. Twice: clip_range_vf None
  (SB3's default) and 0.1.

Layouts (rlscape's): actor = policy_net.0.{weight,bias}, policy_net.2.{weight,bias},
action_net.{weight,bias} (PyTorch nn.Linear order, weight [out, in] row-major); log_std [m];
critic = value_net hidden 0, 2, then value_net (the head). Actions are float32-representable,
since SB3's buffer casts actions to float32 before evaluating them.
"""

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th
from safetensors.numpy import save_file
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common import policies
from stable_baselines3.common.logger import configure

# SB3's preprocess_obs casts a Box observation to float32 (`obs.float()`); the one change to its
# code path here keeps it in float64 so the whole computation is float64 (the observations are
# float32-representable anyway, so the cast would have lost nothing)
policies.preprocess_obs = lambda obs, space, normalize_images=True: obs.double()

th.manual_seed(20261224)
rng = np.random.default_rng(20261224)
N, M, R, BS, EPOCHS = 7, 3, 25, 8, 3
PI, VF = [16, 12], [10, 8]
GAMMA, LAM, CLIP, CLIP_VF, ENT, VFC, LR, MAXG = 0.99, 0.95, 0.2, 0.1, 0.01, 0.5, 3e-3, 0.5
BOUND = 2.0


class Box(gym.Env):
    observation_space = gym.spaces.Box(-np.inf, np.inf, (N,), np.float64)
    action_space = gym.spaces.Box(-BOUND, BOUND, (M,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(N), {}

    def step(self, a):
        return np.zeros(N), 0.0, False, False, {}


def model(clip_vf):
    m = PPO("MlpPolicy", Box(), n_steps=R, batch_size=BS, n_epochs=EPOCHS, learning_rate=LR,
            gamma=GAMMA, gae_lambda=LAM, clip_range=CLIP, clip_range_vf=clip_vf, ent_coef=ENT,
            vf_coef=VFC, max_grad_norm=MAXG, device="cpu", seed=1,
            policy_kwargs=dict(net_arch=dict(pi=PI, vf=VF)))
    m.set_logger(configure(None, []))
    assert m.policy.optimizer.defaults["eps"] == 1e-5  # SB3 sets it for ActorCriticPolicy
    m.policy.double()
    return m


def actor_vec(p):
    e = p.mlp_extractor.policy_net
    return th.cat([t.detach().reshape(-1) for t in
                   (e[0].weight, e[0].bias, e[2].weight, e[2].bias, p.action_net.weight, p.action_net.bias)])


def critic_vec(p):
    e = p.mlp_extractor.value_net
    return th.cat([t.detach().reshape(-1) for t in
                   (e[0].weight, e[0].bias, e[2].weight, e[2].bias, p.value_net.weight, p.value_net.bias)])


def grads(p):
    def g(t):
        return th.zeros_like(t).reshape(-1) if t.grad is None else t.grad.detach().reshape(-1).clone()
    e, v = p.mlp_extractor.policy_net, p.mlp_extractor.value_net
    actor = th.cat([g(t) for t in (e[0].weight, e[0].bias, e[2].weight, e[2].bias, p.action_net.weight, p.action_net.bias)])
    critic = th.cat([g(t) for t in (v[0].weight, v[0].bias, v[2].weight, v[2].bias, p.value_net.weight, p.value_net.bias)])
    return actor.numpy(), g(p.log_std).numpy(), critic.numpy()


# fixed weights: SB3's orthogonal init, then a log-std away from 0 so its gradient is not special
base = model(None)
with th.no_grad():
    base.policy.log_std.copy_(th.tensor([-0.3, 0.2, 0.5]))
state = {k: v.clone() for k, v in base.policy.state_dict().items()}

# the rollout: states, actions (float32-representable), rewards, episode starts (two episodes
# begin mid-buffer), values near V(s) and old log-probs near log π(a|s) so the ratios spread
# over [0.6, 1.5] and the clip binds both ways
obs = rng.normal(size=(R, N)).astype(np.float32).astype(np.float64)
with th.no_grad():
    mu = base.policy.action_net(base.policy.mlp_extractor.forward_actor(th.tensor(obs))).numpy()
    v_now = base.policy.predict_values(th.tensor(obs)).numpy()[:, 0]
acts = (mu + np.exp([-0.3, 0.2, 0.5]) * rng.normal(size=(R, M))).astype(np.float32).astype(np.float64)
rewards = rng.uniform(-2.0, 0.0, R)
starts = np.zeros(R)
starts[[0, 9, 17]] = 1.0
values = v_now + rng.normal(scale=0.3, size=R)
last_value, last_done = np.array([0.37]), np.array([0.0])

buf = RolloutBuffer(R, base.observation_space, base.action_space, device="cpu", gamma=GAMMA, gae_lambda=LAM)
buf.rewards = rewards[:, None].copy()
buf.values = values[:, None].copy()
buf.episode_starts = starts[:, None].copy()
buf.advantages = np.zeros((R, 1))  # reset() made it float32, which would round the GAE
buf.compute_returns_and_advantage(th.tensor(last_value[:, None]), last_done)
adv, ret = buf.advantages[:, 0].copy(), buf.returns[:, 0].copy()

with th.no_grad():
    dist = base.policy.get_distribution(th.tensor(obs))
    logp_now = dist.log_prob(th.tensor(acts)).numpy()
old_logp = logp_now + rng.normal(scale=0.3, size=R)

out = {
    "obs": obs, "actions": acts, "rewards": rewards, "episode_starts": starts, "values": values,
    "last_value": last_value, "last_done": last_done, "advantages": adv, "returns": ret,
    "old_log_probs": old_logp,
    "actor": actor_vec(base.policy).numpy(), "log_std": base.policy.log_std.detach().numpy().copy(),
    "critic": critic_vec(base.policy).numpy(),
}


def losses(p, rows, clip_vf):
    """SB3's PPO.train() loss on the minibatch `rows` (its lines, verbatim in substance)."""
    b = th.tensor(obs[rows])
    values_, log_prob, entropy = p.evaluate_actions(b, th.tensor(acts[rows]))
    values_ = values_.flatten()
    a = th.tensor(adv[rows])
    if len(a) > 1:
        a = (a - a.mean()) / (a.std() + 1e-8)
    ratio = th.exp(log_prob - th.tensor(old_logp[rows]))
    pl = -th.min(a * ratio, a * th.clamp(ratio, 1 - CLIP, 1 + CLIP)).mean()
    ov = th.tensor(values[rows])
    pred = values_ if clip_vf is None else ov + th.clamp(values_ - ov, -clip_vf, clip_vf)
    vl = th.nn.functional.mse_loss(th.tensor(ret[rows]), pred)
    el = -th.mean(entropy)
    return pl, vl, el, ratio, log_prob, entropy, values_


def record(prefix, rows):
    for name, clip_vf in (("", None), ("clipped_", CLIP_VF)):
        parts = losses(base.policy, rows, clip_vf)
        pl, vl, el = parts[:3]
        if name == "":
            ratio, log_prob, entropy, v = parts[3:]
            out[f"{prefix}ratio"] = ratio.detach().numpy()
            out[f"{prefix}log_prob"] = log_prob.detach().numpy()
            out[f"{prefix}entropy"] = entropy.detach().numpy()
            out[f"{prefix}v"] = v.detach().numpy()
            r = ratio.detach().numpy()
            print(f"{prefix or 'batch '}: ratio outside 1 ± {CLIP} in {(np.abs(r - 1) > CLIP).sum()} of {len(r)}")
            comps = (("policy_loss", pl), ("entropy_loss", el))
        else:
            comps = ()
        comps = comps + ((f"{name}value_loss", vl), (f"{name}loss", pl + ENT * el + VFC * vl))
        for key, loss in comps:
            base.policy.zero_grad(set_to_none=True)
            loss.backward(retain_graph=True)
            ga, gl, gc = grads(base.policy)
            out[f"{prefix}{key}"] = np.array([loss.item()])
            out[f"{prefix}grad_{key}_actor"] = ga
            out[f"{prefix}grad_{key}_log_std"] = gl
            out[f"{prefix}grad_{key}_critic"] = gc


record("", np.arange(R))
record("one_", np.array([11]))
if "--dry" not in sys.argv:
    dest = Path(sys.argv[1])
    save_file({k: np.ascontiguousarray(v) for k, v in out.items()}, str(dest / "ppo_losses.safetensors"))

# ONE FULL UPDATE through SB3's own PPO.train(), from the same weights and the same buffer
upd = {}
perms = [rng.permutation(R) for _ in range(EPOCHS)]
upd["perms"] = np.stack(perms).astype(np.int64)
for tag, clip_vf in (("", None), ("vf_", CLIP_VF)):
    m = model(clip_vf)
    m.policy.load_state_dict(state)
    rb = m.rollout_buffer
    rb.rewards, rb.values = rewards[:, None].copy(), values[:, None].copy()
    rb.episode_starts, rb.log_probs = starts[:, None].copy(), old_logp[:, None].copy()
    rb.observations = obs[:, None, :].copy()
    rb.actions = acts[:, None, :].copy()
    rb.advantages = np.zeros((R, 1))  # float64, as above
    rb.compute_returns_and_advantage(th.tensor(last_value[:, None]), last_done)
    assert np.array_equal(rb.advantages[:, 0], adv)
    rb.full, rb.generator_ready = True, False
    handed = iter(perms)
    real = np.random.permutation
    np.random.permutation = lambda n: next(handed)
    try:
        m.train()
    finally:
        np.random.permutation = real
    vals = m.logger.name_to_value
    upd[f"{tag}actor"] = actor_vec(m.policy).numpy()
    upd[f"{tag}log_std"] = m.policy.log_std.detach().numpy().copy()
    upd[f"{tag}critic"] = critic_vec(m.policy).numpy()
    upd[f"{tag}value_loss_mean"] = np.array([vals["train/value_loss"]])
    upd[f"{tag}policy_loss_mean"] = np.array([vals["train/policy_gradient_loss"]])
    upd[f"{tag}last_loss"] = np.array([vals["train/loss"]])
    print(f"update {tag or 'plain'}: clip fraction {vals['train/clip_fraction']:.3f}, "
          f"value loss {vals['train/value_loss']:.4f}")
if "--dry" not in sys.argv:
    save_file({k: np.ascontiguousarray(v) for k, v in upd.items()}, str(dest / "ppo_update.safetensors"))
