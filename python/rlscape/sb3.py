"""Recording Stable-Baselines3's SAC, TD3, DDPG, PPO, A2C and DQN for rlscape: ``RlscapeCallback``.

    from stable_baselines3 import SAC
    from rlscape.sb3 import RlscapeCallback
    model = SAC("MlpPolicy", "Pendulum-v1", seed=0)
    model.learn(5000, callback=RlscapeCallback("runs/sac", snapshot_every=500))
    rlscape.landscape("runs/sac", out="runs/sac/landscape")

Every model is recorded from one environment (``n_envs = 1``) with flat Box observations and
SB3's default ``FlattenExtractor`` (separate flat MLPs); anything else gets one error naming what
to change, before the run directory is made.

What is recorded for SAC, TD3 and DDPG, and when:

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

PPO and A2C (``MlpPolicy``, without gSDE; a Box action space gives a diagonal Gaussian policy,
a Discrete one a categorical):

- **The networks**: the critic is the value net V(s) (``mlp_extractor.value_net`` +
  ``value_net``), the actor the policy net (``mlp_extractor.policy_net`` + ``action_net``), head
  ``gaussian`` with SB3's state-independent ``log_std`` after the MLP's parameters in each
  snapshot row, or ``categorical`` (``action.discrete`` = k; the action is its index).
- **Snapshots** at the start, at every rollout's end before the update learns from it
  (``on_rollout_end``), and after the update (the next ``on_rollout_start``, or the training's
  end): two per rollout at the same step, the rollout's first. ``snapshot_every`` is not used.
- **Reference batches** (label ``step-N`` for the first rollout ending at or after each of
  ``reference_steps``, N its step; ``final`` for the last rollout): the whole rollout buffer as
  the update finds it, after ``compute_returns_and_advantage`` — its states, actions (unclipped,
  as stored), rewards (as stored: with SB3's bootstrap γV(s′) added at a time-limit
  truncation), ``old_values``, ``old_log_probs``, ``advantages`` (unnormalised), ``returns``,
  ``episode_starts``; with the states after each step (``new_obs``, or the info's
  ``terminal_observation`` where an episode ended), ``dones`` 1 where that state is terminal
  (not at a truncation), ``next_actions`` = ``actions`` and ``td_targets`` the one-step target
  r + γ(1 − d)V(s′) of the rollout's value net (where an episode was truncated the stored reward
  already holds γV(s′), and the target is that reward: the bootstrap is not added twice).
  ``reference_size`` is not used.
- **The losses as data**: ``critic_loss`` {critics ["critic"], coefficient ``vf_coef``, targets
  ``returns``, of ``v``, and ``value_clip`` {range, pessimistic false} when PPO's
  ``clip_range_vf`` is set}; ``actor_loss`` PPO ``clipped-surrogate`` {``clip_range``,
  ``normalize_advantage``, ``ent_coef``}, A2C ``policy-gradient`` {``normalize_advantage``,
  ``ent_coef``}. SB3's schedules are evaluated at the last update (config's
  ``clip_range_at_update`` lists them at every update); the advantages are normalised over the
  whole batch, where SB3's PPO normalises each minibatch.
- **Logs**: per step the reward (before SB3's truncation bootstrap), the applied (clipped)
  action, the one-step TD residual r + γ(1 − d)V(s′) − V(s) of the current value net, SB3's last
  logged ``train/value_loss`` and policy loss (``train/policy_gradient_loss``, A2C's
  ``train/policy_loss``), NaN before the first update; episodes and trace states as above.

DQN (Discrete actions): the online Q-network ``q_net`` is the critic and the actor (head
``greedy``), ``q_net_target`` the critic target; ``critic_loss`` {critics ["critic"],
coefficient 1, targets ``td_targets``, of ``q-discrete``, form ``huber``}, ``actor_loss``
{kind ``none``}. Snapshots and reference batches as for SAC (every ``snapshot_every`` steps;
``reference_size`` transitions drawn with a fixed seed), their targets as ``DQN.train()``
computes them: y = r + γ(1 − d)·max_a′ Q_target(s′, a′), ``next_actions`` that argmax. The log's
TD error is y − Q(s, a) under the current weights, its critic loss SB3's ``train/loss``.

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
    from stable_baselines3 import A2C, DDPG, DQN, PPO, SAC, TD3
    from stable_baselines3.common.buffers import ReplayBuffer, RolloutBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.distributions import CategoricalDistribution, DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import FlattenExtractor, MlpExtractor
except ImportError as e:  # pragma: no cover - the message is the point
    raise ImportError(
        "rlscape.sb3 needs torch and stable-baselines3: pip install torch stable-baselines3"
    ) from e

SUPPORTED = (SAC, TD3, DDPG, PPO, A2C, DQN)
ON_POLICY = (PPO, A2C)


def _flat_box(space: Any, what: str) -> int:
    shape = getattr(space, "shape", None)
    if shape is None or len(shape) != 1 or type(space).__name__ != "Box":
        raise TypeError(f"RlscapeCallback records flat Box {what}s; this model's is {space}")
    return int(shape[0])


def _flat_extractor(fe: Any, what: str) -> None:
    if type(fe) is not FlattenExtractor:
        raise TypeError(
            f"RlscapeCallback records separate flat MLPs; this {what} has the features extractor "
            f"{type(fe).__name__} (use the default FlattenExtractor: no features_extractor_class)"
        )


def _activation(seq: Any) -> str:
    spec = spec_from_module(seq)
    return spec["hidden_activation"]


class RlscapeCallback(BaseCallback):
    """Records an SB3 SAC, TD3, DDPG, PPO, A2C or DQN run into ``out`` (a new directory) for
    rlscape's analyses. See the module documentation for what is recorded and when."""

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
                "RlscapeCallback records SAC, TD3, DDPG, PPO, A2C and DQN; this model is "
                f"{type(model).__name__}"
            )
        if self.recorder is not None:
            raise ValueError(
                f"{self.out}: this callback has recorded a run already; give each learn() call a new RlscapeCallback"
            )
        if model.n_envs != 1:
            raise ValueError(f"RlscapeCallback records one environment (n_envs = 1); this model has {model.n_envs}")
        self.kind = "on-policy" if isinstance(model, ON_POLICY) else "dqn" if isinstance(model, DQN) else "off-policy"
        self._episode_return = 0.0
        self._episode_steps = 0
        self._snapped = None
        if self.kind == "on-policy":
            self._init_on_policy()
            return
        if not isinstance(model.replay_buffer, ReplayBuffer) or type(model.replay_buffer).__name__ != "ReplayBuffer":
            raise TypeError(
                f"RlscapeCallback reads SB3's plain ReplayBuffer; this model has {type(model.replay_buffer).__name__}"
            )
        n = _flat_box(model.observation_space, "observation")
        if self.kind == "dqn":
            self._init_dqn(n)
            return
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

    def _environment(self) -> tuple:
        """The environment in words and its dt, for the header."""
        env = self.model.get_env()
        first = getattr(env, "envs", [None])[0]
        spec = getattr(first, "spec", None)
        unwrapped = getattr(first, "unwrapped", None)
        dt = getattr(unwrapped, "dt", None)
        name = f"gymnasium:{spec.id}" if spec is not None else type(unwrapped).__name__
        return name, (float(dt) if isinstance(dt, (int, float)) else None)

    def _init_dqn(self, n: int) -> None:
        """DQN: the online Q-network is the critic and (greedy) the actor, its target the
        critic target; the match loss is SB3's Huber TD loss on Q(s, a) for the batch's a."""
        model = self.model
        space = model.action_space
        if type(space).__name__ != "Discrete":
            raise TypeError(f"RlscapeCallback records DQN on a Discrete action space; this model's is {space}")
        if not isinstance(model.replay_buffer, ReplayBuffer) or type(model.replay_buffer).__name__ != "ReplayBuffer":
            raise TypeError(
                f"RlscapeCallback reads SB3's plain ReplayBuffer; this model has {type(model.replay_buffer).__name__}"
            )
        for net, what in ((model.q_net, "Q-network"), (model.q_net_target, "target Q-network")):
            _flat_extractor(net.features_extractor, what)
        q = spec_from_module(model.q_net.q_net)
        if q["layers"][0] != n or q["layers"][-1] != int(space.n):
            raise TypeError(f"the Q-network maps {q['layers'][0]} inputs to {q['layers'][-1]}; rlscape needs the {n} observations to {space.n} action values")
        name, dt = self._environment()
        self.recorder = Recorder(
            self.out,
            q,
            {**q, "head": {"kind": "greedy"}},
            model.gamma,
            snapshots=["critic", "critic-target", "actor"],
            critic_loss={"critics": ["critic"], "coefficient": 1.0, "targets": "td_targets",
                         "of": "q-discrete", "form": "huber"},
            actor_loss={"kind": "none"},
            signal="reward",
            dtype="f64" if next(model.policy.parameters()).dtype == th.float64 else "f32",
            dt=dt,
            learning_starts=int(model.learning_starts),
            labels={
                "td_error": "TD error of the step's transition",
                "critic_loss": "critic loss (SB3's last logged Huber TD loss)",
                "actor_signal": "none (DQN's policy is greedy in its Q-network)",
            },
            environment=name,
            algorithm=f"sb3:{type(model).__name__}",
            config=self._config(),
            seed=model.seed,
        )
        self._snapshot()

    def _init_on_policy(self) -> None:
        """PPO and A2C: the value net V(s) as the critic, the policy net + its distribution as
        the actor, the losses of SB3's train() as data."""
        model = self.model
        policy = model.policy
        n = _flat_box(model.observation_space, "observation")
        if model.use_sde:
            raise ValueError(f"RlscapeCallback records {type(model).__name__} without gSDE (use_sde=False)")
        if not isinstance(model.rollout_buffer, RolloutBuffer) or type(model.rollout_buffer).__name__ != "RolloutBuffer":
            raise TypeError(
                f"RlscapeCallback reads SB3's plain RolloutBuffer; this model has {type(model.rollout_buffer).__name__}"
            )
        if type(policy) is not ActorCriticPolicy:
            raise TypeError(
                f"RlscapeCallback records SB3's ActorCriticPolicy (\"MlpPolicy\"); this model's policy is {type(policy).__name__}"
            )
        for fe, what in ((policy.pi_features_extractor, "policy"), (policy.vf_features_extractor, "value function")):
            _flat_extractor(fe, what)
        if type(policy.mlp_extractor) is not MlpExtractor:
            raise TypeError(
                f"RlscapeCallback records SB3's MlpExtractor (separate policy and value MLPs); this policy has {type(policy.mlp_extractor).__name__}"
            )
        nn = th.nn
        space = model.action_space
        dist = policy.action_dist
        if type(dist) is DiagGaussianDistribution:
            head = "gaussian"
            m = _flat_box(space, "action")
        elif type(dist) is CategoricalDistribution:
            head = "categorical"
            m = 1
        else:
            raise TypeError(
                f"RlscapeCallback records a diagonal Gaussian (Box) or categorical (Discrete) policy; this one is {type(dist).__name__} on {space}"
            )
        self._actor_mlp = nn.Sequential(*list(policy.mlp_extractor.policy_net), policy.action_net)
        self._critic_mlp = nn.Sequential(*list(policy.mlp_extractor.value_net), policy.value_net)
        critic_spec = spec_from_module(self._critic_mlp)
        actor_spec = spec_from_module(self._actor_mlp, head=head)
        if critic_spec["layers"][0] != n or actor_spec["layers"][0] != n:
            raise TypeError("the policy's MLPs do not take the flat observation (a features extractor?)")
        self.gaussian = head == "gaussian"
        # the update's schedules, at the last update: what the `final` reference's landscape uses
        # (SB3 evaluates them at progress 1 − T/total after the rollout that ends at T)
        start, total, per = model.num_timesteps, model._total_timesteps, model.n_steps * model.n_envs
        rollouts = max(1, -(-(total - start) // per))
        self._updates = [start + per * (i + 1) for i in range(rollouts)]

        def at(schedule: Any, t: int) -> float:
            return float(schedule(1.0 - float(t) / float(total)))

        loss = {"critics": ["critic"], "coefficient": float(model.vf_coef), "targets": "returns", "of": "v"}
        config = self._config()
        if isinstance(model, PPO):
            clip = at(model.clip_range, self._updates[-1])
            config["clip_range_at_update"] = {str(t): at(model.clip_range, t) for t in self._updates}
            if model.clip_range_vf is not None:
                loss["value_clip"] = {"range": at(model.clip_range_vf, self._updates[-1]), "pessimistic": False}
                config["clip_range_vf_at_update"] = {str(t): at(model.clip_range_vf, t) for t in self._updates}
            actor_loss = {"kind": "clipped-surrogate", "clip_range": clip,
                          "normalize_advantage": bool(model.normalize_advantage), "ent_coef": float(model.ent_coef)}
            self._pg_key = "train/policy_gradient_loss"
        else:
            actor_loss = {"kind": "policy-gradient", "normalize_advantage": bool(model.normalize_advantage),
                          "ent_coef": float(model.ent_coef)}
            self._pg_key = "train/policy_loss"
        name, dt = self._environment()
        box = head == "gaussian"
        self.recorder = Recorder(
            self.out,
            critic_spec,
            actor_spec,
            model.gamma,
            action_low=space.low if box else None,
            action_high=space.high if box else None,
            snapshots=["critic", "actor"],
            critic_loss=loss,
            actor_loss=actor_loss,
            signal="reward",
            dtype="f64" if next(policy.parameters()).dtype == th.float64 else "f32",
            dt=dt,
            learning_starts=int(model.n_steps),
            labels={
                "td_error": "one-step TD error r + γ(1 − d)V(s′) − V(s)",
                "critic_loss": "value loss (SB3's last logged)",
                "actor_signal": "policy loss (SB3's last logged)",
            },
            environment=name,
            algorithm=f"sb3:{type(model).__name__}",
            config=config,
            seed=model.seed,
        )
        self._after_pending = False
        self._next_states: list = []
        self._terminals: list = []
        self._ended: list = []
        self._served = set()
        self._snapshot()

    def _config(self) -> dict:
        m = self.model
        keys = ["learning_rate", "buffer_size", "batch_size", "gamma", "tau", "learning_starts",
                "gradient_steps", "ent_coef", "target_entropy", "target_update_interval",
                "policy_delay", "target_policy_noise", "target_noise_clip", "n_steps", "n_epochs",
                "gae_lambda", "vf_coef", "normalize_advantage", "max_grad_norm", "use_rms_prop",
                "exploration_fraction", "exploration_initial_eps", "exploration_final_eps"]
        cfg = {}
        for k in keys:
            v = getattr(m, k, None)
            if isinstance(v, (int, float, str, bool)) or v is None:
                cfg[k] = v
            else:
                cfg[k] = str(v)
        for k in ("train_freq", "clip_range", "clip_range_vf"):
            if hasattr(m, k):
                cfg[k] = str(getattr(m, k))
        cfg["policy_kwargs"] = str(m.policy_kwargs)
        cfg["stable_baselines3"] = __import__("stable_baselines3").__version__
        return cfg

    # ---- per step ----------------------------------------------------------------------------

    def _on_step(self) -> bool:
        if self.kind == "on-policy":
            return self._on_step_on_policy()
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
            if self.kind == "dqn":
                y, _ = self._dqn_targets(nxt, np.array([[reward]]), np.array([[float(terminal)]]))
                with th.no_grad():
                    q = self.model.q_net(self._t(obs.reshape(1, -1)))
                q = q.double().cpu().numpy()[:, int(buffer_action[0, 0])]
                td = float(y[0, 0] - q[0])
            else:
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
            critic_loss=float(logged.get("train/loss" if self.kind == "dqn" else "train/critic_loss", math.nan)),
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
        if self.kind == "on-policy":
            # the last update's weights, at the step of the rollout they learnt from
            if self._after_pending:
                self._snapshot(force=True)
            self.recorder.close("complete")
            return
        self._snapshot()
        if t in self.reference_steps:
            self._reference(f"step-{t}")
        self._reference("final")
        self.recorder.close("complete")

    # ---- what is recorded --------------------------------------------------------------------

    def _t(self, a: np.ndarray) -> "th.Tensor":
        dtype = next(self.model.policy.parameters()).dtype
        return th.as_tensor(a, dtype=dtype, device=self.model.device)

    def _snapshot(self, force: bool = False) -> None:
        t = self.num_timesteps
        if self._snapped == t and not force:
            return
        p = self.model.policy
        if self.kind != "off-policy":
            if self.kind == "dqn":
                nets = {"critic": p.q_net.q_net, "critic_target": p.q_net_target.q_net, "actor": p.q_net.q_net}
            else:
                nets = {"critic": self._critic_mlp,
                        "actor": (self._actor_mlp, p.log_std) if self.gaussian else self._actor_mlp}
            self.recorder.snapshot(t, self.recorder.episode, **nets)
            self._snapped = t
            return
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

    def _dqn_targets(self, next_obs: np.ndarray, rewards: np.ndarray, dones: np.ndarray):
        """DQN.train()'s targets r + γ(1 − d)·max_a′ Q_target(s′, a′) and the a′, float64 [M, 1]."""
        m = self.model
        with th.no_grad():
            q = m.q_net_target(self._t(next_obs))
            best, a2 = q.max(dim=1)
            y = self._t(rewards) + (1 - self._t(dones)) * m.gamma * best.reshape(-1, 1)
        return y.double().cpu().numpy(), a2.double().cpu().numpy().reshape(-1, 1)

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
        if self.kind == "dqn":
            y, a2 = self._dqn_targets(nxt, rewards, dones)
            self.recorder.reference(
                label,
                states=obs,
                actions=actions,
                rewards=rewards.reshape(-1),
                next_states=nxt,
                dones=dones.reshape(-1),
                td_targets=y.reshape(-1),
                next_actions=a2,
                step=self.num_timesteps,
            )
            return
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

    # ---- on-policy: per step, per rollout ------------------------------------------------------

    def _values(self, obs: np.ndarray) -> np.ndarray:
        """V(s) of the current value net, float64 [M]."""
        with th.no_grad():
            v = self.model.policy.predict_values(self._t(obs))
        return v.double().cpu().numpy().reshape(-1)

    def _on_step_on_policy(self) -> bool:
        t = self.num_timesteps
        loc = self.locals
        reward = float(np.asarray(loc["rewards"]).reshape(-1)[0])  # before SB3's truncation bootstrap
        done = bool(np.asarray(loc["dones"]).reshape(-1)[0])
        info = loc["infos"][0]
        obs = np.asarray(self.model._last_obs, dtype=np.float64).reshape(-1)
        nxt = info.get("terminal_observation") if done else None
        nxt = np.asarray(loc["new_obs"] if nxt is None else nxt, dtype=np.float64).reshape(-1)
        terminal = done and not info.get("TimeLimit.truncated", False)
        self._next_states.append(nxt)
        self._terminals.append(float(terminal))
        self._ended.append(float(done))
        applied = np.asarray(loc["clipped_actions"], dtype=np.float64).reshape(-1)
        td = math.nan
        if self.log_td or (self.state_every and t % self.state_every == 0):
            v, v2 = self._values(np.stack([obs, nxt]))
            td = reward + self.model.gamma * (1.0 - float(terminal)) * v2 - v
        logged = self.model.logger.name_to_value
        self.recorder.log_step(
            t,
            reward,
            applied,
            td_error=td if self.log_td else math.nan,
            critic_loss=float(logged.get("train/value_loss", math.nan)),
            actor_loss=float(logged.get(self._pg_key, math.nan)),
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
        return True

    def _on_rollout_start(self) -> None:
        if self.recorder is None or self.kind != "on-policy":
            return
        if self._after_pending:
            # the update's weights, at the step of the rollout it learnt from (its second snapshot)
            self._snapshot(force=True)
            self._after_pending = False
        self._next_states, self._terminals, self._ended = [], [], []

    def _on_rollout_end(self) -> None:
        if self.recorder is None or self.kind != "on-policy":
            return
        t = self.num_timesteps
        # the weights that collected the rollout, before the update learns from it
        self._snapshot(force=True)
        self._after_pending = True
        due = [r for r in self.reference_steps if r <= t and r not in self._served]
        if due:
            self._served.update(due)
            self._rollout_reference(f"step-{t}")
        if t >= self.model._total_timesteps:
            self._rollout_reference("final")

    def _rollout_reference(self, label: str) -> None:
        """The rollout buffer as the update finds it, with the states after each step, terminal
        flags and the one-step targets of the value net that collected it."""
        rb = self.model.rollout_buffer
        k = rb.buffer_size if rb.full else rb.pos
        if k == 0 or len(self._next_states) != k:
            raise RuntimeError(
                f"RlscapeCallback: the rollout holds {k} steps but the callback saw {len(self._next_states)}; "
                "give each learn() call a new RlscapeCallback"
            )
        col = lambda a: np.asarray(a[:k, 0], dtype=np.float64)  # noqa: E731
        obs = col(rb.observations).reshape(k, -1)
        actions = col(rb.actions).reshape(k, -1)
        rewards = col(rb.rewards).reshape(-1)
        nxt = np.stack(self._next_states)
        terminal = np.asarray(self._terminals)
        starts = col(rb.episode_starts).reshape(-1)
        ended = np.asarray(self._ended)  # terminated or truncated
        # y = r + γ(1 − d)V(s′); at a time-limit truncation SB3's buffer reward already holds
        # its bootstrap γV(s′) (the same value net, the same s′), so there y is that reward
        v2 = self._values(nxt)
        y = rewards + self.model.gamma * (1.0 - ended) * v2
        self.recorder.reference(
            label,
            states=obs,
            actions=actions,
            rewards=rewards,
            next_states=nxt,
            dones=terminal,
            td_targets=y,
            next_actions=actions,
            step=self.num_timesteps,
            old_values=col(rb.values).reshape(-1),
            old_log_probs=col(rb.log_probs).reshape(-1),
            advantages=col(rb.advantages).reshape(-1),
            returns=col(rb.returns).reshape(-1),
            episode_starts=starts,
        )
