"""Recording Stable-Baselines3's SAC, TD3 and DDPG for rlscape: ``RlscapeCallback``.

    from stable_baselines3 import SAC
    from rlscape.sb3 import RlscapeCallback
    model = SAC("MlpPolicy", "Pendulum-v1", seed=0)
    model.learn(5000, callback=RlscapeCallback("runs/sac", snapshot_every=500))
    rlscape.landscape("runs/sac", out="runs/sac/landscape")

What is recorded, and when:

- **Snapshots** every ``snapshot_every`` environment steps, at every reference step, at the
  start (the initialisation) and at the end: the actor, the critics (``qf0`` as ``critic``,
  ``qf1`` as ``critic2``), their targets, TD3's and DDPG's target actor, SAC's log α. SB3 calls a
  callback after the environment step and before that step's gradient steps, so a snapshot at
  step t holds the weights after the gradient steps of steps up to t − 1 (the one at the end: of
  every step).
- **Reference batches** at ``reference_steps`` (label ``step-N``) and at the end (``final``):
  ``reference_size`` transitions drawn with a fixed seed from the replay buffer, with fresh
  standard-normal draws ε′ for the bootstrap action a′ and the TD targets computed exactly as
  SB3's ``train()`` computes them from the snapshot's weights — SAC: y = r + γ(1 − d)(min_i
  Q̄_i(s′, a′) − α·log π(a′|s′)), a′ = tanh(μ + σε′), α = exp(log α) as it stands; TD3: a′ =
  clip(π̄(s′) + clip(σ_t·ε′, ±c), ±1), y = r + γ(1 − d)·min_i Q̄_i(s′, a′). Done flags exclude
  time-limit truncations, as SB3's buffer does. Recording draws from its own generator and never
  from numpy's or torch's global ones, so it does not change the training.
- **The losses as data**: SB3's critic loss (SAC ½·Σ_i MSE, TD3 and DDPG Σ_i MSE; pass
  ``critic_loss="primary"`` for the thesis's landscape of the first critic alone) and actor loss
  (SAC α·log π − min_i Q_i, TD3 and DDPG −Q₁(s, π(s))).
- **Logs**: per step the reward, the applied action, the TD error of that transition under the
  current weights (``log_td``, fresh draws), and SB3's last logged critic and actor losses (NaN
  between a log dump and the next update); per episode its length and return (``failed`` when it
  terminated rather than being truncated). States with their TD error every ``state_every``
  steps, for the state–TD map.

The run has no plant rlscape can step; its analyses that need one (J̃_H) say so and are skipped.
"""

from __future__ import annotations

import math
import os
from typing import Any, Iterable, Optional

import numpy as np

from .recorder import Recorder
from .specs import mlp_spec, spec_from_module

try:
    import torch as th
    from stable_baselines3 import DDPG, SAC, TD3
    from stable_baselines3.common.buffers import ReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback
except ImportError as e:  # pragma: no cover - the message is the point
    raise ImportError(
        "rlscape.sb3 needs torch and stable-baselines3: pip install torch stable-baselines3"
    ) from e

SUPPORTED = (SAC, TD3, DDPG)


def _flat_box(space: Any, what: str) -> int:
    shape = getattr(space, "shape", None)
    if shape is None or len(shape) != 1 or type(space).__name__ != "Box":
        raise TypeError(f"RlscapeCallback records flat Box {what}s; this model's is {space}")
    return int(shape[0])


def _activation(seq: Any) -> str:
    spec = spec_from_module(seq)
    return spec["hidden_activation"]


class RlscapeCallback(BaseCallback):
    """Records an SB3 SAC, TD3 or DDPG run into ``out`` (a new directory) for rlscape's
    analyses. See the module documentation for what is recorded and when."""

    def __init__(
        self,
        out: str | os.PathLike,
        snapshot_every: int = 5000,
        reference_steps: Iterable[int] = (),
        reference_size: int = 64,
        seed: int = 0,
        critic_loss: str = "sb3",
        log_td: bool = True,
        state_every: int = 10,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        if snapshot_every < 1 or reference_size < 1 or state_every < 0:
            raise ValueError(
                "snapshot_every and reference_size must be at least 1, state_every at least 0"
            )
        if critic_loss not in ("sb3", "primary"):
            raise ValueError(f"critic_loss = {critic_loss!r}: use \"sb3\" or \"primary\"")
        self.out = os.fspath(out)
        self.snapshot_every = int(snapshot_every)
        self.reference_steps = sorted({int(s) for s in reference_steps})
        self.reference_size = int(reference_size)
        self.seed = int(seed)
        self.critic_loss = critic_loss
        self.log_td = log_td
        self.state_every = int(state_every)
        self.recorder: Optional[Recorder] = None
        self._rng = np.random.default_rng(seed)

    # ---- set-up ------------------------------------------------------------------------------

    def _init_callback(self) -> None:
        model = self.model
        if not isinstance(model, SUPPORTED):
            raise TypeError(
                f"RlscapeCallback records SAC, TD3 and DDPG; this model is {type(model).__name__}"
            )
        if self.recorder is not None:
            raise ValueError(
                f"{self.out}: this callback has recorded a run already; give each learn() call a new RlscapeCallback"
            )
        if model.n_envs != 1:
            raise ValueError(f"RlscapeCallback records one environment; this model has {model.n_envs}")
        if not isinstance(model.replay_buffer, ReplayBuffer) or type(model.replay_buffer).__name__ != "ReplayBuffer":
            raise TypeError(
                f"RlscapeCallback reads SB3's plain ReplayBuffer; this model has {type(model.replay_buffer).__name__}"
            )
        n = _flat_box(model.observation_space, "observation")
        m = _flat_box(model.action_space, "action")
        policy = model.policy
        critic = policy.critic
        self.n_critics = len(critic.q_networks)
        if self.n_critics > 2:
            raise ValueError(f"rlscape records up to two critics; this model has n_critics = {self.n_critics}")
        self.sac = isinstance(model, SAC)
        if self.sac and model.use_sde:
            raise ValueError("RlscapeCallback records SAC without gSDE (use_sde=False)")
        critic_spec = spec_from_module(critic.q_networks[0])
        if critic_spec["layers"][0] != n + m:
            raise TypeError("the critic does not take concat(observation, action) (a features extractor?)")
        if self.sac:
            actor = policy.actor
            latent = spec_from_module(actor.latent_pi) if len(list(actor.latent_pi.children())) else None
            hidden = latent["layers"][1:] if latent else []
            actor_spec = mlp_spec(
                [n] + hidden + [2 * m],
                activation=latent["hidden_activation"] if latent else "relu",
                head="squashed-gaussian",
            )
        else:
            actor_spec = spec_from_module(policy.actor.mu, head="tanh")
        if actor_spec["layers"][0] != n:
            raise TypeError("the actor does not take the flat observation (a features extractor?)")
        twin = self.n_critics == 2
        roles = ["critic", "critic-target", "actor"]
        roles += ["critic2", "critic2-target"] if twin else []
        roles += ["log-alpha"] if self.sac else ["actor-target"]
        critics = ["critic", "critic2"] if twin else ["critic"]
        if self.critic_loss == "primary":
            loss = {"critics": ["critic"], "coefficient": 1.0, "targets": "td_targets"}
        else:
            loss = {"critics": critics, "coefficient": 0.5 if self.sac else 1.0, "targets": "td_targets"}
        if self.sac:
            actor_loss = {"kind": "soft", "critics": critics}
        else:
            actor_loss = {"kind": "critic-value", "critic": "critic", "sign": -1.0, "probe": "states"}
        env = model.get_env()
        spec = getattr(getattr(env, "envs", [None])[0], "spec", None)
        unwrapped = getattr(getattr(env, "envs", [None])[0], "unwrapped", None)
        dt = getattr(unwrapped, "dt", None)
        self.recorder = Recorder(
            self.out,
            critic_spec,
            actor_spec,
            model.gamma,
            action_low=model.action_space.low,
            action_high=model.action_space.high,
            snapshots=roles,
            critic_loss=loss,
            actor_loss=actor_loss,
            signal="reward",
            dtype="f64" if next(policy.parameters()).dtype == th.float64 else "f32",
            dt=float(dt) if isinstance(dt, (int, float)) else None,
            learning_starts=int(model.learning_starts),
            labels={
                "td_error": "TD error of the step's transition",
                "critic_loss": "critic loss (SB3's last logged)",
                "actor_signal": "actor loss (SB3's last logged)",
            },
            environment=f"gymnasium:{spec.id}" if spec is not None else type(unwrapped).__name__,
            algorithm=f"sb3:{type(model).__name__}",
            config=self._config(),
            seed=model.seed,
        )
        self._episode_return = 0.0
        self._episode_steps = 0
        self._snapped = None
        self._snapshot()

    def _config(self) -> dict:
        m = self.model
        keys = ["learning_rate", "buffer_size", "batch_size", "gamma", "tau", "learning_starts",
                "gradient_steps", "ent_coef", "target_entropy", "target_update_interval",
                "policy_delay", "target_policy_noise", "target_noise_clip"]
        cfg = {}
        for k in keys:
            v = getattr(m, k, None)
            if isinstance(v, (int, float, str, bool)) or v is None:
                cfg[k] = v
            else:
                cfg[k] = str(v)
        cfg["train_freq"] = str(m.train_freq)
        cfg["policy_kwargs"] = str(m.policy_kwargs)
        cfg["stable_baselines3"] = __import__("stable_baselines3").__version__
        return cfg

    # ---- per step ----------------------------------------------------------------------------

    def _on_step(self) -> bool:
        t = self.num_timesteps
        loc = self.locals
        reward = float(np.asarray(loc["rewards"]).reshape(-1)[0])
        action = np.asarray(loc["actions"], dtype=np.float64).reshape(-1)
        done = bool(np.asarray(loc["dones"]).reshape(-1)[0])
        info = loc["infos"][0]
        obs = np.asarray(self.model._last_obs, dtype=np.float64).reshape(-1)
        need_td = self.log_td or (self.state_every and t % self.state_every == 0)
        td = math.nan
        if need_td:
            nxt = info.get("terminal_observation") if done else None
            nxt = np.asarray(loc["new_obs"] if nxt is None else nxt, dtype=np.float64).reshape(1, -1)
            terminal = done and not info.get("TimeLimit.truncated", False)
            buffer_action = np.asarray(loc["buffer_actions"], dtype=np.float64).reshape(1, -1)
            y, _, _ = self._targets(nxt, np.array([[reward]]), np.array([[float(terminal)]]), self._rng.standard_normal(buffer_action.shape))
            with th.no_grad():
                q = self.model.critic.q1_forward(self._t(obs.reshape(1, -1)), self._t(buffer_action))
            td = float(y[0, 0] - q.double().cpu().numpy()[0, 0])
        logged = self.model.logger.name_to_value
        self.recorder.log_step(
            t,
            reward,
            action,
            td_error=td if self.log_td else math.nan,
            critic_loss=float(logged.get("train/critic_loss", math.nan)),
            actor_loss=float(logged.get("train/actor_loss", math.nan)),
        )
        if self.state_every and t % self.state_every == 0:
            self.recorder.trace_state(t, obs, td)
        self._episode_return += reward
        self._episode_steps += 1
        if done:
            truncated = bool(info.get("TimeLimit.truncated", False))
            lr = self.model.lr_schedule(self.model._current_progress_remaining)
            self.recorder.log_episode(self._episode_steps, self._episode_return, failed=not truncated, lr=lr)
            self._episode_return, self._episode_steps = 0.0, 0
        # the last step's snapshot waits for its gradient steps: the end takes it
        if t >= self.model._total_timesteps:
            return True
        if t in self.reference_steps:
            self._snapshot()
            self._reference(f"step-{t}")
        elif t % self.snapshot_every == 0:
            self._snapshot()
        return True

    def _on_training_end(self) -> None:
        if self.recorder is None:
            return
        t = self.num_timesteps
        self._snapshot()
        if t in self.reference_steps:
            self._reference(f"step-{t}")
        self._reference("final")
        self.recorder.close("complete")

    # ---- what is recorded --------------------------------------------------------------------

    def _t(self, a: np.ndarray) -> "th.Tensor":
        dtype = next(self.model.policy.parameters()).dtype
        return th.as_tensor(a, dtype=dtype, device=self.model.device)

    def _snapshot(self) -> None:
        t = self.num_timesteps
        if self._snapped == t:
            return
        p = self.model.policy
        nets = {"critic": p.critic.q_networks[0], "critic_target": p.critic_target.q_networks[0]}
        if self.n_critics == 2:
            nets["critic2"] = p.critic.q_networks[1]
            nets["critic2_target"] = p.critic_target.q_networks[1]
        if self.sac:
            nets["actor"] = p.actor
            nets["log_alpha"] = self._log_alpha()
        else:
            nets["actor"] = p.actor.mu
            nets["actor_target"] = p.actor_target.mu
        self.recorder.snapshot(t, self.recorder.episode, **nets)
        self._snapped = t

    def _log_alpha(self) -> float:
        m = self.model
        if m.log_ent_coef is not None:
            return float(m.log_ent_coef.detach().cpu().reshape(-1)[0])
        return float(th.log(m.ent_coef_tensor).cpu().reshape(-1)[0])

    def _targets(self, next_obs: np.ndarray, rewards: np.ndarray, dones: np.ndarray, eps: np.ndarray):
        """SB3's TD targets for these transitions with the draws ``eps`` (train()'s formulas),
        and the bootstrap actions a′ in the policy's units. float64 arrays [M, 1], [M, m]."""
        m = self.model
        p = m.policy
        with th.no_grad():
            s2 = self._t(next_obs)
            e = self._t(eps)
            if self.sac:
                mean, log_std, _ = p.actor.get_action_dist_params(s2)
                gaussian = mean + log_std.exp() * e
                a2 = th.tanh(gaussian)
                log_prob = p.actor.action_dist.proba_distribution(mean, log_std).log_prob(a2, gaussian)
                q = th.cat(p.critic_target(s2, a2), dim=1)
                q, _ = th.min(q, dim=1, keepdim=True)
                alpha = th.exp(m.log_ent_coef.detach()) if m.log_ent_coef is not None else m.ent_coef_tensor
                q = q - alpha * log_prob.reshape(-1, 1)
            else:
                noise = (e * m.target_policy_noise).clamp(-m.target_noise_clip, m.target_noise_clip)
                a2 = (p.actor_target(s2) + noise).clamp(-1, 1)
                q = th.cat(p.critic_target(s2, a2), dim=1)
                q, _ = th.min(q, dim=1, keepdim=True)
            y = self._t(rewards) + (1 - self._t(dones)) * m.gamma * q
        return y.double().cpu().numpy(), a2.double().cpu().numpy(), eps

    def _reference(self, label: str) -> None:
        """``reference_size`` transitions of the replay buffer, drawn with the callback's own
        seed, and their targets from the current weights."""
        rb = self.model.replay_buffer
        size = rb.buffer_size if rb.full else rb.pos
        if size == 0:
            return
        rng = np.random.default_rng([self.seed, self.num_timesteps])
        idx = np.sort(rng.choice(size, size=min(self.reference_size, size), replace=False))
        obs = rb.observations[idx, 0].astype(np.float64).reshape(len(idx), -1)
        if rb.optimize_memory_usage:
            nxt = rb.observations[(idx + 1) % rb.buffer_size, 0]
        else:
            nxt = rb.next_observations[idx, 0]
        nxt = nxt.astype(np.float64).reshape(len(idx), -1)
        vn = self.model._vec_normalize_env
        if vn is not None:
            obs, nxt = vn.normalize_obs(obs), vn.normalize_obs(nxt)
        actions = rb.actions[idx, 0].astype(np.float64).reshape(len(idx), -1)
        dones = (rb.dones[idx, 0] * (1 - rb.timeouts[idx, 0])).astype(np.float64).reshape(-1, 1)
        rewards = rb.rewards[idx, 0].astype(np.float64).reshape(-1, 1)
        if vn is not None:
            rewards = vn.normalize_reward(rewards).astype(np.float64)
        eps = rng.standard_normal(actions.shape)
        y, a2, eps = self._targets(nxt, rewards, dones, eps)
        self.recorder.reference(
            label,
            states=obs,
            actions=actions,
            rewards=rewards.reshape(-1),
            next_states=nxt,
            dones=dones.reshape(-1),
            td_targets=y.reshape(-1),
            next_actions=a2,
            next_noise=eps,
            step=self.num_timesteps,
        )
