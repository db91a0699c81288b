"""Return surfaces on any Gymnasium environment (Sullivan et al. 2022), from Python.

``rlscape.surface(run, env=lambda: gym.make("Pendulum-v1"), grid=31, episodes=8)`` scores
every point of the actor landscape's plane (``rlscape.landscape(run, net="actor")`` with the
same ``directions``, ``reference``, ``grid`` and ``seed``: the grids align point for point) by
``episodes`` evaluation episodes of the run's deterministic policy with those weights:

- the policy is the one the run's analysis section describes, in the precision its networks
  computed in: TD3's and DDPG's actor, SAC's tanh of the Gaussian's mean, PPO's and A2C's
  Gaussian mean, a categorical's or DQN's argmax; mapped to the environment's units and
  clipped to its bounds as SB3's ``predict(deterministic=True)`` does;
- episode k of every point is reset with seed ``seed + k`` (recorded in the result), so every
  point meets the same initial states and the surface is smooth in the weights, not the noise;
- an episode runs until the environment says ``terminated`` or ``truncated`` (its own time
  limit), or ``horizon`` steps; its return is the undiscounted sum of the rewards;
- the episodes run on a Gymnasium vector environment of ``n_envs`` copies (autoreset off, each
  copy reset by hand with its episode's seed), and each step computes every copy's action in
  one call into rlscape's networks, one weight vector per copy.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Callable, Optional

import numpy as np

from . import _rlscape


@dataclass
class GymSurface:
    """A return surface: ``mean_return[i, j]`` at center + alpha[i]·delta + beta[j]·eta."""

    alpha: np.ndarray
    beta: np.ndarray
    mean_return: np.ndarray
    #: [Nα, Nβ, K]: each episode's return
    returns: np.ndarray
    #: [Nα, Nβ, K]: each episode's length in steps
    steps: np.ndarray
    #: [Nα, Nβ]: the share of the episodes that ended ``terminated`` (not by a time limit)
    termination_rate: np.ndarray
    #: the seed each episode k was reset with
    seeds: list
    center: np.ndarray
    delta: np.ndarray
    eta: np.ndarray
    trajectory: np.ndarray
    reference_snapshot: int
    directions: str
    env_steps: int = 0
    extra: dict = field(default_factory=dict)

    def _repr_html_(self) -> str:
        na, nb = self.mean_return.shape
        c = self.mean_return[na // 2, nb // 2]
        return (
            f"<b>rlscape return surface</b>: {na}×{nb} points × {len(self.seeds)} episodes "
            f"({self.directions} plane, reference snapshot {self.reference_snapshot}); "
            f"mean return at the centre {c:.4g}, range [{np.nanmin(self.mean_return):.4g}, "
            f"{np.nanmax(self.mean_return):.4g}]; {self.env_steps} environment steps"
        )


def _check(name: str, v: Any, least: int) -> int:
    if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < least:
        raise ValueError(f"{name} = {v!r}: give a whole number ≥ {least}")
    return int(v)


def surface(
    run_dir: str | os.PathLike,
    env: Optional[Callable[[], Any]] = None,
    grid: int = 31,
    episodes: int = 8,
    directions: str = "pca",
    reference: str = "final",
    seed: int = 0,
    horizon: Optional[int] = None,
    n_envs: int = 32,
    precision: str = "run",
    half_width: Optional[float] = None,
) -> GymSurface:
    """The return surface of the run in ``run_dir`` on the environment ``env()`` makes (a
    Gymnasium ``Env`` factory, e.g. ``lambda: gym.make("Pendulum-v1")``); see the module
    documentation for what is evaluated and how."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    grid = _check("grid", grid, 3)
    episodes = _check("episodes", episodes, 1)
    n_envs = _check("n_envs", n_envs, 1)
    seed = _check("seed", seed, 0)
    if horizon is not None:
        horizon = _check("horizon", horizon, 1)
    if env is None:
        raise ValueError(
            "env: give a function that makes the Gymnasium environment, e.g. lambda: gym.make(\"Pendulum-v1\") "
            "(a run on one of rlscape's own plants: `rlscape surface RUN --out DIR` on the command line)"
        )
    if not callable(env):
        raise ValueError("env: give a function that makes the environment, e.g. lambda: gym.make(\"Pendulum-v1\")")
    plane = _rlscape.actor_plane(os.fspath(run_dir), directions, grid, reference, seed, half_width)
    pol = _rlscape.Policies(os.fspath(run_dir), precision)
    center, delta, eta = plane["center"], plane["delta"], plane["eta"]
    alpha, beta = plane["alpha"], plane["beta"]
    na, nb = len(alpha), len(beta)
    jobs = [(i, j, k) for i in range(na) for j in range(nb) for k in range(episodes)]
    n_envs = min(n_envs, len(jobs))
    venv = SyncVectorEnv([env] * n_envs, autoreset_mode=AutoresetMode.DISABLED)
    try:
        space = venv.single_action_space
        if isinstance(space, gym.spaces.Discrete):
            cast = lambda a: a[:, 0].astype(space.dtype)  # noqa: E731
        elif isinstance(space, gym.spaces.Box) and len(space.shape) == 1:
            cast = lambda a: a.astype(space.dtype)  # noqa: E731
        else:
            raise ValueError(f"env: rlscape's policies act on a flat Box or a Discrete action space; this one is {space}")
        obs_space = venv.single_observation_space
        if not (isinstance(obs_space, gym.spaces.Box) and len(obs_space.shape) == 1):
            raise ValueError(f"env: rlscape's policies read a flat Box observation; this one is {obs_space}")
        returns = np.zeros((na, nb, episodes))
        steps = np.zeros((na, nb, episodes), dtype=np.int64)
        terminated = np.zeros((na, nb, episodes), dtype=bool)

        def weights(job):
            i, j, _ = job
            return center + alpha[i] * delta + beta[j] * eta

        slot = list(jobs[:n_envs])
        queue = iter(jobs[n_envs:])
        pol.set_weights(np.stack([weights(job) for job in slot]))
        obs, _ = venv.reset(seed=[seed + job[2] for job in slot])
        active = np.ones(n_envs, dtype=bool)
        # each copy's running episode, summed in the copy's order of steps (as SB3's loop sums)
        acc = np.zeros(n_envs)
        count = np.zeros(n_envs, dtype=np.int64)
        cap = np.iinfo(np.int64).max if horizon is None else horizon
        total = 0
        while active.any():
            a = pol.act(np.asarray(obs, dtype=np.float64).reshape(n_envs, -1))
            obs, r, term, trunc, _ = venv.step(cast(a))
            term, trunc = np.asarray(term), np.asarray(trunc)
            acc[active] += np.asarray(r, dtype=np.float64)[active]
            count[active] += 1
            total += int(active.sum())
            ended = term | trunc
            finished = active & (ended | (count >= cap))
            # an idle copy that ends is reset too (autoreset off: the vector environment refuses
            # to step a copy that ended)
            done = finished | (ended & ~active)
            if not done.any():
                continue
            # each finished copy takes the next episode, reset with that episode's seed (an idle
            # copy is reset too: the vector environment steps every copy)
            seeds: list = [None] * n_envs
            for s in np.flatnonzero(done):
                if not active[s]:
                    seeds[s] = 0
                    continue
                i, j, k = slot[s]
                returns[i, j, k], steps[i, j, k], terminated[i, j, k] = acc[s], count[s], bool(term[s])
                acc[s], count[s] = 0.0, 0
                job = next(queue, None)
                if job is None:
                    active[s] = False
                    seeds[s] = 0
                    continue
                slot[s] = job
                pol.set_row(int(s), np.ascontiguousarray(weights(job)))
                seeds[s] = seed + job[2]
            obs, _ = venv.reset(seed=seeds, options={"reset_mask": done})
    finally:
        venv.close()
    return GymSurface(
        alpha=alpha,
        beta=beta,
        mean_return=returns.mean(axis=2),
        returns=returns,
        steps=steps,
        termination_rate=terminated.mean(axis=2),
        seeds=[seed + k for k in range(episodes)],
        center=center,
        delta=delta,
        eta=eta,
        trajectory=plane["trajectory"],
        reference_snapshot=int(plane["reference_snapshot"]),
        directions=plane["directions"],
        env_steps=total,
    )
