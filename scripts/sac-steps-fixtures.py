"""Oracle values for several SAC gradient steps, from PyTorch (tests/fixtures/oracles/
sac_steps.safetensors), written from Stable-Baselines3's documented `SAC.train` order in plain
PyTorch, without any of rlscape's code.

Run once, in any virtualenv with torch, numpy and safetensors (the test venv has them):

    python scripts/sac-steps-fixtures.py tests/fixtures/oracles/sac_steps.safetensors

A replay buffer of capacity 40 receives 55 transitions (so it wraps: position k mod 40 holds
transition k), then 5 gradient steps run, each on a minibatch of 8 drawn indices with its noise
ε (for π on s) and ε′ (for a′ on s′) given, Adam states (torch.optim.Adam, defaults) carried
over between steps. Each step, as SB3 does it:
1. a_π, log π(a_π|s) = the actor's squashed-Gaussian sample on s (with ε), kept for step 5;
2. α = exp(log α), then the temperature loss −mean(log α·(log π + H̄)) and its Adam step;
3. y = r + γ(1 − d)(min Q̄ᵢ(s′, a′) − α log π(a′|s′)) with a′ from ε′ (no gradient);
4. the critics' loss ½Σᵢ MSE(Qᵢ(s, a), y) and their Adam step;
5. the actor's loss mean(α log π(a_π|s) − min Qᵢ(s, a_π)) with the updated critics, its step;
6. Polyak: Q̄ ← (1 − τ)Q̄ + τQ.
Networks: ReLU MLPs; the actor [n, h, h, 2m] whose last layer stacks the mean and log-std
heads (log σ clamped to [−20, 2]); log π = Σ[N(u; μ, σ)] − Σ ln(1 − tanh(u)² + 10⁻⁶).
Saved: the buffer's transitions in push order, the initial parameters, each step's indices and
noise, the parameters and log α after each step, and the deterministic actions tanh(μ(s)) of
the final actor on the buffer's first 6 states.
"""

import sys

import numpy as np
import torch
from safetensors.numpy import save_file

torch.set_default_dtype(torch.float64)
torch.manual_seed(20261217)
rng = np.random.default_rng(20261217)
N, M, H, CAP, PUSHED, B, STEPS = 7, 3, 16, 40, 55, 8, 5
GAMMA, TAU, LR = 0.99, 0.05, 3e-3
TARGET_ENTROPY = -float(M)


def mlp(sizes):
    mods = []
    for k, (i, o) in enumerate(zip(sizes[:-1], sizes[1:])):
        mods.append(torch.nn.Linear(i, o))
        if k + 2 < len(sizes):
            mods.append(torch.nn.ReLU())
    return torch.nn.Sequential(*mods)


actor = mlp([N, H, H, 2 * M])
critics = [mlp([N + M, H, H, 1]) for _ in range(2)]
targets = [mlp([N + M, H, H, 1]) for _ in range(2)]
for t, c in zip(targets, critics):
    t.load_state_dict(c.state_dict())
log_alpha = torch.zeros(1, requires_grad=True)
opt_actor = torch.optim.Adam(actor.parameters(), lr=LR)
opt_critic = torch.optim.Adam([p for c in critics for p in c.parameters()], lr=LR)
opt_alpha = torch.optim.Adam([log_alpha], lr=LR)
vec = lambda net: torch.nn.utils.parameters_to_vector(net.parameters()).detach().numpy().copy()


def sample(obs, eps):
    out = actor(obs)
    mu, log_std = out[:, :M], out[:, M:].clamp(-20.0, 2.0)
    u = mu + log_std.exp() * eps
    a = torch.tanh(u)
    normal = torch.distributions.Normal(mu, log_std.exp())
    logp = normal.log_prob(u).sum(dim=1) - torch.log(1 - a * a + 1e-6).sum(dim=1)
    return a, logp


# the buffer: 55 transitions pushed into a ring of 40
pushed = {
    "obs": rng.uniform(-1, 1, (PUSHED, N)),
    "actions": rng.uniform(-1, 1, (PUSHED, M)),
    "rewards": rng.uniform(-2, 0, PUSHED),
    "next_obs": rng.uniform(-1, 1, (PUSHED, N)),
    "dones": (rng.uniform(0, 1, PUSHED) < 0.15).astype(np.float64),
}
ring = {k: np.zeros((CAP,) + v.shape[1:]) for k, v in pushed.items()}
for i in range(PUSHED):
    for k in ring:
        ring[k][i % CAP] = pushed[k][i]

out = {f"pushed_{k}": v for k, v in pushed.items()}
out.update({"init_actor": vec(actor), "init_critic1": vec(critics[0]), "init_critic2": vec(critics[1])})
for step in range(STEPS):
    idx = rng.integers(0, CAP, B)
    eps, eps2 = rng.normal(size=(B, M)), rng.normal(size=(B, M))
    t = lambda k: torch.tensor(ring[k][idx])
    obs, act, rew, obs2, done = t("obs"), t("actions"), t("rewards"), t("next_obs"), t("dones")
    a_pi, logp = sample(obs, torch.tensor(eps))                                  # 1
    alpha = log_alpha.detach().exp()                                              # 2
    alpha_loss = -(log_alpha * (logp + TARGET_ENTROPY).detach()).mean()
    opt_alpha.zero_grad()
    alpha_loss.backward()
    opt_alpha.step()
    with torch.no_grad():                                                         # 3
        a2, logp2 = sample(obs2, torch.tensor(eps2))
        q2 = torch.min(*[q(torch.cat([obs2, a2], dim=1))[:, 0] for q in targets])
        y = rew + (1 - done) * GAMMA * (q2 - alpha * logp2)
    q_loss = 0.5 * sum(torch.nn.functional.mse_loss(q(torch.cat([obs, act], dim=1))[:, 0], y) for q in critics)
    opt_critic.zero_grad()                                                        # 4
    q_loss.backward()
    opt_critic.step()
    q_pi = torch.min(*[q(torch.cat([obs, a_pi], dim=1))[:, 0] for q in critics])  # 5
    actor_loss = (alpha * logp - q_pi).mean()
    opt_actor.zero_grad()
    actor_loss.backward()
    opt_actor.step()
    with torch.no_grad():                                                         # 6
        for tq, q in zip(targets, critics):
            for pt, p in zip(tq.parameters(), q.parameters()):
                pt.mul_(1 - TAU).add_(TAU * p)
    out[f"step{step}_idx"] = idx.astype(np.int64)
    out[f"step{step}_eps"] = eps
    out[f"step{step}_eps_next"] = eps2
    out[f"step{step}_actor"] = vec(actor)
    for k in range(2):
        out[f"step{step}_critic{k + 1}"] = vec(critics[k])
        out[f"step{step}_target{k + 1}"] = vec(targets[k])
    out[f"step{step}_log_alpha"] = log_alpha.detach().numpy().copy()
with torch.no_grad():
    out["deterministic_obs"] = pushed["obs"][:6].copy()
    out["deterministic_actions"] = torch.tanh(actor(torch.tensor(pushed["obs"][:6]))[:, :M]).numpy().copy()
save_file({k: np.ascontiguousarray(v) for k, v in out.items()}, sys.argv[1])
