"""Oracle values for TD3's losses, gradients and several gradient steps, from PyTorch
(tests/fixtures/oracles/td3_steps.safetensors), written from Stable-Baselines3's documented
`TD3.train` order in plain PyTorch, without any of rlscape's code.

Run once, in any virtualenv with torch, numpy and safetensors (the test venv has them):

    python scripts/td3-steps-fixtures.py tests/fixtures/oracles/td3_steps.safetensors

A replay buffer of capacity 40 receives 55 transitions (so it wraps: position k mod 40 holds
transition k). First, at the initial parameters and step 0's minibatch: the smoothed bootstrap
actions a′, the targets y, the critic loss and its gradients, the actor loss and its gradient.
Then 5 gradient steps run (SB3's `_n_updates` 1 to 5, so steps 2 and 4 are the delayed ones),
each on a minibatch of 8 drawn indices with the standard-normal draws ε′ of its target
smoothing given, Adam states (torch.optim.Adam, defaults) carried over between steps. Each
step, as SB3 does it:
1. a′ = clamp(π̄(s′) + clamp(σ·ε′, −c, c), −1, 1), y = r + (1 − d)·γ·min(Q̄₁, Q̄₂)(s′, a′),
   no gradient;
2. the critics' loss Σᵢ MSE(Qᵢ(s, a), y) (no ½) and their Adam step (one Adam over both);
3. on every policy_delay-th step only: the actor's loss −mean Q₁(s, π(s)) with the updated
   critic 1 and its Adam step, then Polyak Q̄ᵢ ← (1 − τ)Q̄ᵢ + τQᵢ for both critics and
   π̄ ← (1 − τ)π̄ + τπ for the actor.
Networks: ReLU MLPs with hidden widths [16, 12]; the actor [n, 16, 12, m] with a tanh output
(SB3's `Actor.mu`), the critics [n + m, 16, 12, 1]. The smoothing σ = 0.4 (SB3: 0.2) so the
clip at c = 0.5 binds in the fixture's draws, and the actor's output bias is set to
[1.2, −1.2, 0.6] so that the clamp of a′ to ±1 binds too.
Saved: the buffer's transitions in push order, the initial parameters, the one-shot losses and
gradients, each step's indices and draws, the parameters after each step, and the actions
π(s) of the final actor on the buffer's first 6 states.
"""

import sys

import numpy as np
import torch
from safetensors.numpy import save_file

torch.set_default_dtype(torch.float64)
torch.manual_seed(20261224)
rng = np.random.default_rng(20261224)
N, M, ARCH, CAP, PUSHED, B, STEPS = 7, 3, [16, 12], 40, 55, 8, 5
GAMMA, TAU, LR = 0.99, 0.05, 3e-3
POLICY_DELAY, SIGMA, CLIP = 2, 0.4, 0.5


def mlp(sizes, tanh=False):
    mods = []
    for k, (i, o) in enumerate(zip(sizes[:-1], sizes[1:])):
        mods.append(torch.nn.Linear(i, o))
        if k + 2 < len(sizes):
            mods.append(torch.nn.ReLU())
    if tanh:
        mods.append(torch.nn.Tanh())
    return torch.nn.Sequential(*mods)


actor = mlp([N] + ARCH + [M], tanh=True)
with torch.no_grad():  # an output bias that puts π near the bound, so a′'s clamp binds
    actor[4].bias.copy_(torch.tensor([1.2, -1.2, 0.6]))
actor_target = mlp([N] + ARCH + [M], tanh=True)
actor_target.load_state_dict(actor.state_dict())
critics = [mlp([N + M] + ARCH + [1]) for _ in range(2)]
targets = [mlp([N + M] + ARCH + [1]) for _ in range(2)]
for t, c in zip(targets, critics):
    t.load_state_dict(c.state_dict())
opt_actor = torch.optim.Adam(actor.parameters(), lr=LR)
opt_critic = torch.optim.Adam([p for c in critics for p in c.parameters()], lr=LR)
vec = lambda net: torch.nn.utils.parameters_to_vector(net.parameters()).detach().numpy().copy()
grad_vec = lambda net: torch.cat([p.grad.reshape(-1) for p in net.parameters()]).numpy().copy()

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
draws = [(rng.integers(0, CAP, B), rng.normal(size=(B, M))) for _ in range(STEPS)]


def batch(idx):
    t = lambda k: torch.tensor(ring[k][idx])
    return t("obs"), t("actions"), t("rewards"), t("next_obs"), t("dones")


def target(obs2, rew, done, eps2):
    with torch.no_grad():
        noise = (torch.tensor(eps2) * SIGMA).clamp(-CLIP, CLIP)
        a2 = (actor_target(obs2) + noise).clamp(-1, 1)
        q2 = torch.min(*[q(torch.cat([obs2, a2], dim=1))[:, 0] for q in targets])
        return a2, rew + (1 - done) * GAMMA * q2


# the losses and gradients at the initial parameters, on step 0's minibatch
obs, act, rew, obs2, done = batch(draws[0][0])
a2, y = target(obs2, rew, done, draws[0][1])
q_loss = sum(torch.nn.functional.mse_loss(q(torch.cat([obs, act], dim=1))[:, 0], y) for q in critics)
for c in critics:
    c.zero_grad()
q_loss.backward()
out.update({
    "once_next_actions": a2.numpy().copy(),
    "once_td_targets": y.numpy().copy(),
    "once_critic_loss": np.array([q_loss.item()]),
    "once_grad_critic1": grad_vec(critics[0]),
    "once_grad_critic2": grad_vec(critics[1]),
})
actor_loss = -critics[0](torch.cat([obs, actor(obs)], dim=1)).mean()
actor.zero_grad()
actor_loss.backward()
out.update({"once_actor_loss": np.array([actor_loss.item()]), "once_grad_actor": grad_vec(actor)})
# both clips bind in these draws (the fixture's point): say how often
eps = np.stack([d[1] for d in draws])
print(f"|σε′| > c in {(np.abs(SIGMA * eps) > CLIP).sum()} of {eps.size} draws;",
      f"a′ clamped at ±1 in {(a2.abs() == 1).sum().item()} of {a2.numel()} (step 0)")

n_updates = 0
for step, (idx, eps2) in enumerate(draws):
    n_updates += 1
    obs, act, rew, obs2, done = batch(idx)
    _, y = target(obs2, rew, done, eps2)                                                  # 1
    q_loss = sum(torch.nn.functional.mse_loss(q(torch.cat([obs, act], dim=1))[:, 0], y) for q in critics)
    opt_critic.zero_grad()                                                                # 2
    q_loss.backward()
    opt_critic.step()
    if n_updates % POLICY_DELAY == 0:                                                     # 3
        actor_loss = -critics[0](torch.cat([obs, actor(obs)], dim=1)).mean()
        opt_actor.zero_grad()
        actor_loss.backward()
        opt_actor.step()
        with torch.no_grad():
            for tq, q in zip(targets, critics):
                for pt, p in zip(tq.parameters(), q.parameters()):
                    pt.mul_(1 - TAU).add_(TAU * p)
            for pt, p in zip(actor_target.parameters(), actor.parameters()):
                pt.mul_(1 - TAU).add_(TAU * p)
        out[f"step{step}_actor_loss"] = np.array([actor_loss.item()])
    out[f"step{step}_idx"] = idx.astype(np.int64)
    out[f"step{step}_eps_next"] = eps2
    out[f"step{step}_critic_loss"] = np.array([q_loss.item()])
    out[f"step{step}_actor"] = vec(actor)
    out[f"step{step}_actor_target"] = vec(actor_target)
    for k in range(2):
        out[f"step{step}_critic{k + 1}"] = vec(critics[k])
        out[f"step{step}_target{k + 1}"] = vec(targets[k])
with torch.no_grad():
    out["deterministic_obs"] = pushed["obs"][:6].copy()
    out["deterministic_actions"] = actor(torch.tensor(pushed["obs"][:6])).numpy().copy()
save_file({k: np.ascontiguousarray(v) for k, v in out.items()}, sys.argv[1])
