"""Recording a run from a hand-written PyTorch loop (CleanRL style) through rlscape's Rust writer.

The run directory is the one ``rlscape train`` writes (format rlscape-run/3): a killed process
leaves a readable run that reads as ``interrupted``, every snapshot being checkpointed as it is
taken.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Iterable, Optional, Sequence

import numpy as np

from . import _rlscape
from .specs import _to_numpy, flatten, spec_from_module

# snapshot role → tensor name in snapshots.safetensors
ROLES = {
    "critic": "critic",
    "critic2": "critic2",
    "critic-target": "critic_target",
    "critic2-target": "critic2_target",
    "actor": "actor",
    "actor-target": "actor_target",
    "log-alpha": "log_alpha",
}
_NAMES = {v: k for k, v in ROLES.items()}


def _role(r: str) -> str:
    r = _NAMES.get(r, r)
    if r not in ROLES:
        raise ValueError(f"snapshot role {r!r} is unknown; use one of {', '.join(ROLES.values())}")
    return r


def _vector(x: Any, m: int, name: str) -> list:
    try:
        v = np.broadcast_to(np.asarray(x, dtype=np.float64), (m,))
    except ValueError:
        raise ValueError(f"`{name}` = {x!r}: give one number or {m} (one per action)") from None
    return [float(a) for a in v]


def _floats(x: Any, name: str) -> Any:
    """Integer and boolean actions, dones and episode starts as float64 (an index, a flag);
    everything else as it is, for ``_to_numpy`` to check."""
    if name not in ("actions", "next_actions", "dones", "episode_starts"):
        return x
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    a = np.asarray(x)
    return a.astype(np.float64) if a.dtype.kind in "biu" else x


def _finite(v: Any, name: str, what: str) -> float:
    """``v`` as a float when it is a finite number, else a ValueError naming ``name``."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {v!r}: give {what}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} = {v!r}: give a finite number ({what})")
    return x


class Recorder:
    """Records an actor–critic run into ``out`` for rlscape's analyses.

    ``critic_spec`` and ``actor_spec`` are specs (``rlscape.mlp_spec``) or the modules themselves
    (``nn.Sequential`` MLPs); the critic takes concat(state, action), or the state alone when
    ``critic_loss`` is a dict with ``"of": "v"`` (a value function V(s): PPO, A2C) or ``"of":
    "q-discrete"`` (Q(s, ·), one output per discrete action: DQN). ``gamma`` is the discount of
    the targets. The action space is ``[action_low, action_high]``; the environment receives
    ``action_offset + action_scale · a`` for the policy's action ``a`` (by default the map from
    the actor's output range onto the bounds, so an SB3 actor in [−1, 1] and a CleanRL actor that
    outputs the environment's units both work; a ``gaussian`` actor acts in the environment's
    units, scale 1, offset 0). A ``categorical`` or ``greedy`` actor of k outputs acts in
    Gymnasium's ``Discrete(k)``: its action is the index, one component, and ``action_low`` and
    ``action_high`` may be left out. ``snapshots`` lists the networks each
    ``snapshot`` call will give (roles ``critic``, ``critic2``, ``critic_target``,
    ``critic2_target``, ``actor``, ``actor_target``, ``log_alpha``); by default those the losses
    need.

    ``critic_loss``: the match loss's critics and coefficient, L = coefficient · Σ_i MSE(Q_i, y):
    ``"sum"`` (every critic, coefficient 1: CleanRL and SB3's TD3), ``"sb3-sac"`` (every critic,
    ½), ``"primary"`` (the first critic alone), or a dict as in run.json. ``actor_loss``: by
    default SAC's soft loss for a squashed-Gaussian actor, else −Q₁(x, π(x)) over the reference
    states for a reward critic (+J for a cost critic); or a dict as in run.json.

    On-policy losses are dicts as in run.json: ``critic_loss`` ``{"critics": ["critic"],
    "coefficient": vf_coef, "targets": "returns", "of": "v"}`` (with ``"value_clip": {"range": c,
    "pessimistic": b}`` for PPO's clipped value), ``actor_loss`` ``{"kind": "clipped-surrogate",
    "clip_range", "normalize_advantage", "ent_coef"}``, ``{"kind": "policy-gradient", ...}`` or
    ``{"kind": "none"}``; their reference batches are rollouts (``reference(...,
    old_values=..., ...)``).

    ``signal`` is ``"reward"`` (the default) or ``"cost"``; ``dtype`` the precision the networks
    compute in (``"f32"``, torch's default, or ``"f64"``). The rest is provenance.
    """

    def __init__(
        self,
        out: str | os.PathLike,
        critic_spec: Any,
        actor_spec: Any,
        gamma: float,
        *,
        action_low: Any = None,
        action_high: Any = None,
        action_scale: Any = None,
        action_offset: Any = None,
        snapshots: Optional[Iterable[str]] = None,
        critic_loss: Any = "sum",
        actor_loss: Optional[dict] = None,
        signal: str = "reward",
        signal_divisor: float = 1.0,
        dtype: str = "f32",
        dt: Optional[float] = None,
        learning_starts: int = 0,
        labels: Optional[dict] = None,
        environment: Optional[str] = None,
        algorithm: str = "pytorch",
        config: Any = None,
        seed: Optional[int] = None,
    ):
        # the numbers a header carries, each named when it is not a finite one (JSON has no
        # NaN); their ranges are the analysis section's to check, in the writer
        gamma = _finite(gamma, "gamma", "a discount in [0, 1]")
        signal_divisor = _finite(signal_divisor, "signal_divisor", "a positive number")
        if dt is not None:
            dt = _finite(dt, "dt", "a positive number of seconds, or None")
        critic = critic_spec if isinstance(critic_spec, dict) else spec_from_module(critic_spec)
        actor = actor_spec if isinstance(actor_spec, dict) else spec_from_module(actor_spec)
        head = actor["head"]["kind"]
        of = critic_loss.get("of", "q") if isinstance(critic_loss, dict) else "q"
        k = actor["layers"][-1] if head in ("categorical", "greedy") else None
        if of == "q":
            n = critic["layers"][0] - (actor["layers"][-1] // (2 if head == "squashed-gaussian" else 1))
            m = critic["layers"][0] - actor["layers"][0]
            if k is not None or m < 1 or n != actor["layers"][0]:
                raise ValueError(
                    f"critic_spec takes {critic['layers'][0]} inputs and actor_spec maps "
                    f"{actor['layers'][0]} states to {actor['layers'][-1]} outputs ({head} head): "
                    "the critic must take concat(state, action); a critic of the state alone "
                    "takes critic_loss={..., \"of\": \"v\"} (or \"q-discrete\")"
                )
        else:
            n = critic["layers"][0]
            m = 1 if k is not None else actor["layers"][-1] // (2 if head == "squashed-gaussian" else 1)
            if actor["layers"][0] != n:
                raise ValueError(
                    f"critic_spec takes {n} inputs and actor_spec {actor['layers'][0]}: a critic "
                    f"of of = {of!r} takes the state, as the actor does"
                )
        if k is not None:
            # Gymnasium's Discrete(k): the index as the one action component
            for name, v, want in (("action_low", action_low, 0.0), ("action_high", action_high, k - 1.0)):
                if v is not None and _vector(v, 1, name) != [want]:
                    raise ValueError(
                        f"`{name}` = {v!r}: a {head} actor of {k} actions acts in Discrete({k}); "
                        f"leave it out (it is {want:g})"
                    )
            action_low, action_high, action_scale, action_offset = 0.0, k - 1.0, 1.0, 0.0
        elif action_low is None or action_high is None:
            raise ValueError("Recorder: give action_low and action_high (the action space's bounds)")
        low, high = _vector(action_low, m, "action_low"), _vector(action_high, m, "action_high")
        out_range = actor["output_scale"] if head == "tanh" else 1.0
        unit = ("linear", "gaussian")  # act in the environment's units
        if action_scale is None:
            action_scale = [0.5 * (h - lo) / out_range for lo, h in zip(low, high)] if head not in unit else 1.0
        if action_offset is None:
            action_offset = [0.5 * (h + lo) for lo, h in zip(low, high)] if head not in unit else 0.0
        # the roles the losses need, unless told
        if snapshots is None:
            snapshots = ["critic", "actor"]
            if critic_loss == "sb3-sac" or head == "squashed-gaussian":
                snapshots.append("critic2")
            if head == "squashed-gaussian":
                snapshots.append("log-alpha")
        roles = list(dict.fromkeys(_role(r) for r in snapshots))
        twin = "critic2" in roles
        critics = ["critic", "critic2"] if twin else ["critic"]
        if isinstance(critic_loss, str):
            forms = {"sum": (critics, 1.0), "sb3-sac": (critics, 0.5), "primary": (["critic"], 1.0)}
            if critic_loss not in forms:
                raise ValueError(
                    f"critic_loss = {critic_loss!r}: use \"sum\", \"sb3-sac\", \"primary\" or a dict"
                )
            cs, coef = forms[critic_loss]
            critic_loss = {"critics": cs, "coefficient": coef, "targets": "td_targets"}
        if actor_loss is None:
            if head in ("gaussian", "categorical"):
                raise ValueError(
                    f"Recorder: a {head} actor's loss is on-policy; give actor_loss as a dict "
                    "({\"kind\": \"clipped-surrogate\", ...} or {\"kind\": \"policy-gradient\", ...})"
                )
            if head == "greedy":
                actor_loss = {"kind": "none"}
            elif head == "squashed-gaussian":
                actor_loss = {"kind": "soft", "critics": critics}
            else:
                sign = -1.0 if signal == "reward" else 1.0
                actor_loss = {"kind": "critic-value", "critic": "critic", "sign": sign, "probe": "states"}
        analysis = {
            "networks": {"critic": critic, "actor": actor},
            "snapshots": {ROLES[r]: r for r in roles},
            "gamma": float(gamma),
            "state_dim": int(n),
            "action": {
                "low": low,
                "high": high,
                "scale": _vector(action_scale, m, "action_scale"),
                "offset": _vector(action_offset, m, "action_offset"),
                **({"discrete": int(k)} if k is not None else {}),
            },
            "signal": signal,
            "signal_divisor": float(signal_divisor),
            "dtype": dtype,
            "dt": dt,
            "learning_starts": int(learning_starts),
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "labels": labels
            or {
                "td_error": "TD error",
                "critic_loss": "critic loss",
                "actor_signal": "actor loss",
            },
        }
        header = {
            "algorithm": algorithm,
            "plant": None,
            "environment": environment,
            "config": config,
            "seed": seed,
            "analysis": analysis,
        }
        self.out = os.fspath(out)
        self.analysis = analysis
        try:
            text = json.dumps(header, allow_nan=False)
        except ValueError:
            raise ValueError(
                "Recorder: a value of the header (action_low, action_high, action_scale, "
                "action_offset, labels, config) is NaN or infinite; give finite numbers"
            ) from None
        self._w = _rlscape.Writer(self.out, text)
        self._specs = {ROLES[r]: (critic if r.startswith("critic") else actor) for r in roles if r != "log-alpha"}
        self._names = {ROLES[r] for r in roles}
        self._diverged = False
        self.episode = 0

    # ---- recording -------------------------------------------------------------------------

    def snapshot(self, step: int, episode: Optional[int] = None, **nets: Any) -> None:
        """One snapshot at training ``step``: every network the recorder was told of, each an
        ``nn.Module``, a state dict or a flat array (``critic=...``, ``actor=...``,
        ``critic2=...``, ``critic_target=...``, ``actor_target=...``), and ``log_alpha`` (a
        number or a one-element tensor). It is on disk when this returns."""
        row = {}
        for name, value in nets.items():
            key = name
            if name not in self._names:
                raise ValueError(
                    f"snapshot: `{key}` was not declared; the recorder takes {sorted(self._names)} "
                    "(pass snapshots=[...] to Recorder)"
                )
            if name == "log_alpha":
                a = _to_numpy(value, key).reshape(-1)
                if a.size != 1:
                    raise ValueError(f"`log_alpha` has {a.size} values; pass one number")
                row[name] = a.astype(np.float64)
            else:
                row[name] = np.ascontiguousarray(flatten(value, self._specs[name], key))
        self._w.snapshot(int(step), int(self.episode if episode is None else episode), row)

    def reference(
        self,
        label: str,
        states: Any,
        actions: Any,
        rewards: Any,
        next_states: Any,
        dones: Any,
        td_targets: Any,
        next_actions: Any = None,
        next_noise: Any = None,
        step: Optional[int] = None,
        episode: Optional[int] = None,
        *,
        old_values: Any = None,
        old_log_probs: Any = None,
        advantages: Any = None,
        returns: Any = None,
        episode_starts: Any = None,
    ) -> None:
        """A reference batch ``label`` (``"final"``, ``"step-N"``, ``"episode-N"``): M transitions
        and their TD targets ``td_targets`` computed as the training computes them, at the
        snapshot taken at ``step`` (or at the end of ``episode``). ``actions`` and
        ``next_actions`` (the action each target bootstraps on) are in the policy's units;
        ``next_noise`` the standard-normal draws behind a squashed-Gaussian ``next_actions``.
        ``rewards`` are costs for a cost-signal run. Every value must be finite.

        An on-policy learner's batch is its rollout buffer as the update finds it, with all five
        of ``old_values`` (V(s) of the snapshot that collected it), ``old_log_probs``,
        ``advantages`` (unnormalised), ``returns`` and ``episode_starts``; its ``next_states``
        are the states after each step (the terminal observation where an episode ended),
        ``td_targets`` the one-step targets r + γ(1 − d)·V(s′). A discrete action is its index
        (integers are taken)."""
        signal = "rewards" if self.analysis["signal"] == "reward" else "costs"
        batch = {
            "states": states,
            "actions": actions,
            signal: rewards,
            "next_states": next_states,
            "next_actions": actions if next_actions is None else next_actions,
            "dones": dones,
            "td_targets": td_targets,
        }
        if next_noise is not None:
            batch["next_noise"] = next_noise
        rollout = {
            "old_values": old_values,
            "old_log_probs": old_log_probs,
            "advantages": advantages,
            "returns": returns,
            "episode_starts": episode_starts,
        }
        given = [k for k, v in rollout.items() if v is not None]
        if given and len(given) != len(rollout):
            missing = [k for k in rollout if k not in given]
            raise ValueError(
                f"reference `{label}`: a rollout batch gives all of {', '.join(rollout)}; "
                f"this one lacks {', '.join(missing)}"
            )
        batch.update({k: v for k, v in rollout.items() if v is not None})
        batch = {k: np.ascontiguousarray(_to_numpy(_floats(v, k), k)) for k, v in batch.items()}
        self._w.reference(label, batch, step, episode)
        self._w.checkpoint()

    def log_step(
        self,
        step: int,
        reward: float,
        action: Sequence[float],
        td_error: float = math.nan,
        critic_loss: float = math.nan,
        actor_loss: float = math.nan,
        episode: Optional[int] = None,
    ) -> None:
        """One row of the step log: the reward (or cost) and the applied action of ``step``, and
        the losses where known (NaN when not)."""
        cost = -float(reward) if self.analysis["signal"] == "reward" else float(reward)
        a = np.asarray(_to_numpy(_floats(action, "actions"), "action"), dtype=np.float64).reshape(-1)
        ep = self.episode if episode is None else episode
        self._w.log_step(
            int(step), int(ep), float(td_error), float(critic_loss), float(actor_loss), cost, a.tolist()
        )

    def log_episode(
        self, steps: int, ret: float, failed: bool = False, lr: float = math.nan, episode: Optional[int] = None
    ) -> None:
        """One row of episodes.csv (the episode counter moves on)."""
        ep = self.episode if episode is None else int(episode)
        self._w.log_episode(ep, int(steps), float(ret), bool(failed), float(lr))
        self.episode = ep + 1

    def trace_state(self, step: int, state: Any, td_error: float = math.nan) -> None:
        """A state visited at ``step`` with its TD error (the state–TD map, the actor loss's
        probe states)."""
        self._w.trace_state(int(step), np.asarray(_to_numpy(state, "state"), dtype=np.float64).reshape(-1).tolist(), float(td_error))

    def diverged(self, step: int, reason: str) -> None:
        """Mark the run diverged at ``step`` (stop taking snapshots: they end at the last finite
        one)."""
        self._w.mark_diverged(int(step), str(reason))
        self._diverged = True

    def checkpoint(self) -> None:
        """Flush the logs and the manifest (each snapshot and reference batch does this too)."""
        self._w.checkpoint()

    def close(self, status: str = "complete") -> str:
        """Finish the run: ``"complete"`` (or ``"diverged"`` after ``diverged``) or
        ``"interrupted"``. Returns the status written."""
        if status not in ("complete", "interrupted", "diverged"):
            raise ValueError(f"status = {status!r}: use \"complete\", \"interrupted\" or \"diverged\"")
        if status == "diverged" and not self._diverged:
            raise ValueError("status = \"diverged\": call diverged(step, reason) first, at the step it diverged")
        return self._w.close(status == "interrupted")

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # an exception (Ctrl-C included) leaves the run interrupted, and readable
        try:
            self.close("interrupted" if exc_type is not None else "complete")
        except ValueError:
            pass  # closed already
