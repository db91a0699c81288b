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
  one call into rlscape's networks, one weight vector per copy;
- with ``out=``, the files and figures of ``rlscape surface`` (which refuses a run without one of
  rlscape's plants), every actor snapshot scored by the same episodes.

``rlscape.scan(run, env=...)`` is Sullivan et al.'s cliff scan on the same terms: at every actor
snapshot k, the direction d_k that the run's own actor objective descends (filter-normalised on
w_k), and the return at w_k + s·d_k for ``grid`` step sizes s from 0 to ``max_step``. A cliff is
a step j whose return drops to at most half of step j − 1's (measured above the scan's minimum)
*and* by more than a quarter of the whole scan's range.

Without ``env``, both run on the run's own plant exactly as ``rlscape surface`` (``--scan
gradient``) does, and with ``out=`` write the command's files byte for byte.
"""

from __future__ import annotations

import contextlib
import json
import os
from dataclasses import dataclass, field
from typing import Any, Callable, Optional

import numpy as np

from . import _rlscape
from . import figures as _fig
from .analyses import _g, _head, _span, _table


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
    #: the run directory it was computed from
    run: Optional[str] = None

    def _repr_html_(self) -> str:
        na, nb = self.mean_return.shape
        return _head("Return surface", f": {na}×{nb} points × {len(self.seeds)} episodes on the "
                     f"{self.directions} plane, reference snapshot {self.reference_snapshot}", self.run) + _table([
            ("mean return at the centre", _g(self.mean_return[na // 2, nb // 2])),
            ("mean return on the grid", _span(self.mean_return)),
            ("episodes terminated", f"{100 * float(np.mean(self.termination_rate)):.1f} %"),
            ("environment steps", self.env_steps),
        ])

    def figure(self):
        """A plotly contour of ``mean_return`` (α across, β up) with the actor's trajectory,
        start green and end red; needs plotly."""
        return _fig.surface_figure(self)


def _check(name: str, v: Any, least: int) -> int:
    if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < least:
        raise ValueError(f"{name} = {v!r}: give a whole number ≥ {least}")
    return int(v)


def _counts(grid, episodes, n_envs, seed, horizon):
    """The whole-number arguments of a surface or scan, checked."""
    return (_check("grid", grid, 3), _check("episodes", episodes, 1), _check("n_envs", n_envs, 1),
            _check("seed", seed, 0), None if horizon is None else _check("horizon", horizon, 1))


def _plant_precision(precision):
    if precision != "run":
        raise ValueError(f"precision = {precision!r}: a plant's episodes compute as `rlscape surface` does; "
                         "leave precision out")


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
    out: Optional[str | os.PathLike] = None,
    spread: float = 0.05,
) -> "GymSurface | Surface":
    """The return surface of the run in ``run_dir`` on the environment ``env()`` makes (a
    Gymnasium ``Env`` factory, e.g. ``lambda: gym.make("Pendulum-v1")``); see the module
    documentation for what is evaluated and how. With ``out``, also scores every actor
    snapshot by the same episodes and writes what ``rlscape surface`` writes for a plant:
    surface.json, surface.safetensors (J̃_H NaN: no plant; a failure is a ``terminated``
    episode) and the figures, beside the actor loss and the critic's landscape on the plane.

    Without ``env``, the run's own plant (a run of ``rlscape train``) is flown as ``rlscape
    surface`` flies it — K episodes from the plant's initial state moved by ±``spread`` — and a
    :class:`Surface` returned; ``n_envs`` does not apply."""
    grid, episodes, n_envs, seed, horizon = _counts(grid, episodes, n_envs, seed, horizon)
    if env is None:
        return _plant_surface(run_dir, out, directions, reference, grid, episodes, horizon, spread, seed,
                              half_width, precision)
    if not callable(env):
        raise ValueError("env: give a function that makes the environment, e.g. lambda: gym.make(\"Pendulum-v1\")")
    plane = _rlscape.actor_plane(os.fspath(run_dir), directions, grid, reference, seed, half_width)
    pol = _rlscape.Policies(os.fspath(run_dir), precision)
    center, delta, eta = plane["center"], plane["delta"], plane["eta"]
    alpha, beta = plane["alpha"], plane["beta"]
    na, nb = len(alpha), len(beta)
    points = [center + a * delta + b * eta for a in alpha for b in beta]
    returns, steps, terminated, total, first_obs = _fly(env, pol, points, episodes, seed, horizon, n_envs)
    shape = (na, nb, episodes)
    result = GymSurface(
        alpha=alpha,
        beta=beta,
        mean_return=returns.reshape(shape).mean(axis=2),
        returns=returns.reshape(shape),
        steps=steps.reshape(shape),
        termination_rate=terminated.reshape(shape).mean(axis=2),
        seeds=[seed + k for k in range(episodes)],
        center=center,
        delta=delta,
        eta=eta,
        trajectory=plane["trajectory"],
        reference_snapshot=int(plane["reference_snapshot"]),
        directions=plane["directions"],
        env_steps=total,
        run=os.fspath(run_dir),
    )
    if out is not None:
        # the files of `rlscape surface`: they score every actor snapshot too (the learning
        # curve in return), by the same episodes
        from .runs import load_run

        snaps = list(np.asarray(load_run(run_dir).snapshots["actor"], dtype=np.float64))
        s_ret, s_steps, s_term, s_total, _ = _fly(env, pol, snaps, episodes, seed, horizon, n_envs)
        def score(r, t, n):
            # [mean return, termination rate, mean steps] per weight vector
            return np.stack([v.reshape(-1, episodes).mean(axis=1) for v in (r, t, n)], axis=1)

        cap = horizon if horizon is not None else int(steps.max())
        text = _rlscape.write_gym_surface(
            os.fspath(run_dir), os.fspath(out), directions, grid, reference, seed, half_width, episodes, cap,
            score(returns, terminated.astype(np.float64), steps.astype(np.float64)),
            score(s_ret, s_term.astype(np.float64), s_steps.astype(np.float64)),
            first_obs,
        )
        result.extra["json"] = json.loads(text)
        result.env_steps += s_total
    return result


def _fly(env, pol, weights, episodes, seed, horizon, n_envs):
    """Episodes k = 0..K−1 (reset with seed + k) of the policy at each weight vector of
    `weights`: returns, steps and terminated flags [W·K] (weight-major), the steps flown, and the
    K initial observations."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    jobs = [(w, k) for w in range(len(weights)) for k in range(episodes)]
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
        returns = np.zeros(len(jobs))
        steps = np.zeros(len(jobs), dtype=np.int64)
        terminated = np.zeros(len(jobs), dtype=bool)
        first_obs = np.zeros((episodes, obs_space.shape[0]))
        slot = list(range(n_envs))
        queue = iter(range(n_envs, len(jobs)))
        pol.set_weights(np.stack([weights[jobs[q][0]] for q in slot]))
        obs, _ = venv.reset(seed=[seed + jobs[q][1] for q in slot])
        for s, q in enumerate(slot):
            first_obs[jobs[q][1]] = obs[s]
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
            # each finished copy takes the next episode, reset with that episode's seed
            seeds: list = [None] * n_envs
            for s in np.flatnonzero(done):
                if not active[s]:
                    seeds[s] = 0
                    continue
                q = slot[s]
                returns[q], steps[q], terminated[q] = acc[s], count[s], bool(term[s])
                acc[s], count[s] = 0.0, 0
                nxt = next(queue, None)
                if nxt is None:
                    active[s] = False
                    seeds[s] = 0
                    continue
                slot[s] = nxt
                pol.set_row(int(s), np.ascontiguousarray(weights[jobs[nxt][0]]))
                seeds[s] = seed + jobs[nxt][1]
            obs, _ = venv.reset(seed=seeds, options={"reset_mask": done})
    finally:
        venv.close()
    return returns, steps, terminated, total, first_obs




@dataclass
class Surface:
    """A return surface on rlscape's own plant, as ``rlscape surface`` makes it:
    ``mean_return[i, j]``, ``j_tilde_h`` and ``failure_rate`` at center + alpha[i]·delta +
    beta[j]·eta; ``json`` is surface.json in full."""

    alpha: np.ndarray
    beta: np.ndarray
    mean_return: np.ndarray
    j_tilde_h: np.ndarray
    failure_rate: np.ndarray
    #: the actor loss on the same grid, when the run's actor landscape could be built
    actor_loss: Optional[np.ndarray]
    center: np.ndarray
    delta: np.ndarray
    eta: np.ndarray
    json: dict = field(repr=False)
    run: Optional[str] = None

    @property
    def trajectory(self) -> np.ndarray:
        return np.asarray(self.json["trajectory"], dtype=np.float64).reshape(-1, 2)

    def _repr_html_(self) -> str:
        j = self.json
        na, nb = self.mean_return.shape
        return _head("Return surface", f": {na}×{nb} points × {j['episodes']} episodes on the "
                     f"{j['directions']} plane, reference snapshot {j['reference_snapshot']}", self.run) + _table([
            ("return at the reference", _g(j["return_at_reference"])),
            ("J̃_H at the reference", _g(j["j_tilde_h_at_reference"])),
            ("mean return on the grid", _span(self.mean_return)),
            ("cliffs along α, β", f"{len(j['cliffs_along_alpha'])}, {len(j['cliffs_along_beta'])}"),
            ("plant steps", j["steps_simulated"]),
        ])

    def figure(self):
        """A plotly contour of ``mean_return`` (α across, β up) with the actor's trajectory;
        needs plotly."""
        return _fig.plant_surface_figure(self)


@dataclass
class Scan:
    """Sullivan et al.'s cliff scan: ``mean_return[k, j]`` at actor snapshot k moved by
    ``steps[j]`` along its own descent direction; ``cliffs`` the [k, j] the rule marks;
    ``json`` is scan.json in full. On a Gymnasium environment ``j_tilde_h`` is NaN and
    ``failure_rate`` the share of episodes that ended ``terminated``."""

    steps: np.ndarray
    mean_return: np.ndarray
    j_tilde_h: np.ndarray
    failure_rate: np.ndarray
    gradient_norm: np.ndarray
    cliffs: list
    json: dict = field(repr=False)
    env_steps: int = 0
    run: Optional[str] = None

    @property
    def snapshot_episodes(self) -> np.ndarray:
        return np.asarray(self.json["snapshot_episodes"])

    def _repr_html_(self) -> str:
        k, n = self.mean_return.shape
        rows = len({c[0] for c in self.cliffs})
        return _head("Gradient scan", f": {k} snapshots × {n} step sizes up to {_g(self.steps[-1])}",
                     self.run) + _table([
            ("return at step 0", _span(self.mean_return[:, 0])),
            ("return over the scan", _span(self.mean_return)),
            ("cliffs", f"{len(self.cliffs)} in {rows} of the {k} snapshots"),
            ("steps simulated", self.json["steps_simulated"]),
        ])

    def figure(self):
        """A plotly heatmap of the return over (step size, snapshot), cliffs marked; needs
        plotly."""
        return _fig.scan_figure(self)


def _plant_surface(run_dir, out, directions, reference, grid, episodes, horizon, spread, seed, half_width,
                   precision):
    _plant_precision(precision)
    with _no_plant_says_env():
        d = _rlscape.plant_surface(os.fspath(run_dir), None if out is None else os.fspath(out), directions,
                                   reference, grid, episodes, horizon, float(spread), seed, half_width)
    return Surface(alpha=np.asarray(json.loads(d["json"])["alpha"]),
                   beta=np.asarray(json.loads(d["json"])["beta"]), mean_return=d["mean_return"],
                   j_tilde_h=d["j_tilde_h"], failure_rate=d["failure_rate"], actor_loss=d.get("actor_loss"),
                   center=d["center"], delta=d["delta"], eta=d["eta"], json=json.loads(d["json"]),
                   run=os.fspath(run_dir))


@contextlib.contextmanager
def _no_plant_says_env():
    """A run without one of rlscape's plants (an SB3 run on a Gymnasium environment) needs ``env``:
    the command's refusal, with what to pass."""
    try:
        yield
    except ValueError as e:
        if "needs a plant that rlscape can step" not in str(e):
            raise
        raise ValueError(f"env: {e}; give env=lambda: gym.make(...) to fly it on its Gymnasium environment") from None


def _scan_result(d: dict, run_dir, env_steps: int = 0) -> Scan:
    j = json.loads(d["json"])
    return Scan(steps=np.asarray(j["steps"]), mean_return=d["mean_return"], j_tilde_h=d["j_tilde_h"],
                failure_rate=d["failure_rate"], gradient_norm=np.asarray(j["gradient_norm"]),
                cliffs=[tuple(c) for c in j["cliffs"]], json=j, env_steps=env_steps, run=os.fspath(run_dir))


def scan(
    run_dir: str | os.PathLike,
    env: Optional[Callable[[], Any]] = None,
    grid: int = 31,
    max_step: float = 1.0,
    episodes: int = 8,
    reference: str = "final",
    seed: int = 0,
    horizon: Optional[int] = None,
    n_envs: int = 32,
    precision: str = "run",
    out: Optional[str | os.PathLike] = None,
    spread: float = 0.05,
) -> Scan:
    """Sullivan et al.'s cliff scan of the run in ``run_dir`` (see the module documentation):
    ``grid`` step sizes from 0 to ``max_step`` along each actor snapshot's own descent direction
    (the actor objective at the reference ``reference``), each scored by ``episodes`` episodes
    on the environment ``env()`` makes — episode k reset with seed ``seed + k`` — or, without
    ``env``, on the run's own plant as ``rlscape surface --scan gradient`` scores it. With
    ``out``, writes scan.json, scan.safetensors and the figure there."""
    grid, episodes, n_envs, seed, horizon = _counts(grid, episodes, n_envs, seed, horizon)
    if not (isinstance(max_step, (int, float)) and np.isfinite(max_step) and max_step > 0):
        raise ValueError(f"max_step = {max_step!r}: give a positive step (1 by default)")
    o = None if out is None else os.fspath(out)
    if env is None:
        _plant_precision(precision)
        with _no_plant_says_env():
            d = _rlscape.plant_scan(os.fspath(run_dir), o, reference, grid, float(max_step), episodes, horizon,
                                    float(spread), seed)
        return _scan_result(d, run_dir)
    if not callable(env):
        raise ValueError("env: give a function that makes the environment, e.g. lambda: gym.make(\"Pendulum-v1\")")
    plan = _rlscape.scan_points(os.fspath(run_dir), grid, float(max_step), reference)
    pol = _rlscape.Policies(os.fspath(run_dir), precision)
    points = list(plan["points"])
    returns, steps, terminated, total, first_obs = _fly(env, pol, points, episodes, seed, horizon, n_envs)
    per = lambda v: np.asarray(v, dtype=np.float64).reshape(-1, episodes).mean(axis=1)  # noqa: E731
    scores = np.stack([per(returns), per(terminated), per(steps)], axis=1)
    cap = horizon if horizon is not None else int(steps.max())
    d = _rlscape.gym_scan(os.fspath(run_dir), o, grid, float(max_step), reference, seed, episodes, cap, scores,
                          first_obs)
    return _scan_result(d, run_dir, env_steps=total)
