"""Landscapes, views, Hessians, geometry, stability and robustness of a run, computed by
rlscape's Rust crates."""

from __future__ import annotations

import html
import json
import os
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import _rlscape
from . import figures as _fig


def _table(rows: list[tuple[str, object]]) -> str:
    """A result's summary rows as a small HTML table, every key and value escaped."""
    e = lambda v: html.escape(str(v))  # noqa: E731
    cells = "".join(f"<tr><th style='text-align:left'>{e(k)}</th><td>{e(v)}</td></tr>" for k, v in rows)
    return f"<table>{cells}</table>"


def _head(what: str, rest: str = "", run=None) -> str:
    """A result's summary line: ``what`` in bold, then ``rest`` and the run it is of, escaped."""
    of = "" if run is None else f" (run {run})"
    return f"<b>{html.escape(what)}</b>{html.escape(rest + of)}"


def _g(x) -> str:
    return "–" if x is None else f"{x:.6g}"


def _span(a) -> str:
    """[min, max] of the finite values of ``a``, or – when there is none."""
    a = np.asarray(a, dtype=np.float64)
    a = a[np.isfinite(a)]
    return "–" if a.size == 0 else f"[{_g(a.min())}, {_g(a.max())}]"


@dataclass
class Landscape:
    """A loss landscape on the plane w = center + α·delta + β·eta.

    ``loss[i, j]`` is the loss at (``alpha[i]``, ``beta[j]``); ``indices`` and
    ``indices_grid_relative`` are the thesis's indices (sharpness, basin areas, log κ, ...) in
    plane and grid-relative units; ``trajectory`` is every snapshot projected on the plane
    ``[N, 2]``, ``residuals`` the share of each snapshot's distance from the reference that lies
    off the plane; ``json`` is landscape.json in full. ``center``, ``delta`` and ``eta`` hold
    the parameters of the networks in ``json["perturbed"]``, side by side.
    """

    alpha: np.ndarray
    beta: np.ndarray
    loss: np.ndarray
    center: np.ndarray
    delta: np.ndarray
    eta: np.ndarray
    json: dict = field(repr=False)
    out: Optional[str] = None
    #: wall-clock seconds of the steps: directions, trajectory, grid, indices
    seconds: dict = field(default_factory=dict, repr=False)
    #: the run directory it was computed from
    run: Optional[str] = None

    @property
    def indices(self) -> dict:
        return self.json["indices"]

    @property
    def indices_grid_relative(self) -> dict:
        return self.json["indices_grid_relative"]

    @property
    def trajectory(self) -> np.ndarray:
        return np.asarray(self.json["trajectory"], dtype=np.float64).reshape(-1, 2)

    @property
    def residuals(self) -> np.ndarray:
        return np.asarray(self.json["trajectory_residual"], dtype=np.float64)

    @property
    def trajectory_loss(self) -> np.ndarray:
        return np.asarray(self.json["trajectory_loss"], dtype=np.float64)

    @property
    def loss_at_reference(self) -> float:
        return self.json["loss_at_reference"]

    def weights(self, i: int, j: int) -> np.ndarray:
        """The parameters at grid point (i, j): center + alpha[i]·delta + beta[j]·eta."""
        return self.center + self.alpha[i] * self.delta + self.beta[j] * self.eta

    def _repr_html_(self) -> str:
        j = self.json
        na, nb = self.loss.shape
        ix = self.indices
        return _head("Landscape", f" of the {j['net']} loss: {na}×{nb} grid on the {_fig._directions(j)}, "
                     f"reference {j['reference']} (snapshot {j['reference_snapshot']})", self.run) + _table([
            ("loss at the reference", _g(self.loss_at_reference)),
            ("loss on the grid", _span(self.loss)),
            ("snapshots on the path", len(self.trajectory)),
            ("sharpness (ε " + _g(ix.get("epsilon")) + ")", _g(ix.get("sharpness"))),
            ("log κ", _g(ix.get("log_kappa"))),
        ])

    def figure(self):
        """A plotly contour of ``loss`` (α across, β up) with the trajectory, start green and
        end red, as ``rlscape landscape``'s contour figure; needs plotly."""
        return _fig.landscape_figure(self)


def landscape(
    run_dir: str | os.PathLike,
    out: str | os.PathLike | None = None,
    net: str = "critic",
    directions: str = "pca",
    grid: int = 51,
    reference: str = "final",
    seed: int = 0,
    margin: float = 1.25,
    min_half: float = 1.0,
    epsilon: float = 0.1,
    rho: float = 0.25,
    fit_cells: float = 3.0,
    precision: str = "run",
    half_width: float | None = None,
) -> Landscape:
    """The critic match loss landscape (``net="critic"``) or the actor loss landscape
    (``net="actor"``) of the run in ``run_dir``, as its analysis section defines the loss.

    ``directions``: ``"pca"`` (of the snapshots), ``"random"`` or ``"filter"`` (Li et al.'s
    filter-normalised pair, seeded by ``seed``); ``grid`` points per axis; ``reference``:
    ``"final"``, ``"step-N"`` or ``"episode-N"``, a reference batch of the run; ``margin`` and
    ``min_half`` size the grid around the trajectory; ``epsilon``, ``rho`` and ``fit_cells`` are
    the indices' parameters. ``precision``: ``"run"`` evaluates the critic in the precision the
    run's networks computed in (float32 for torch's default), ``"f64"`` in float64.
    ``half_width`` fixes both axes' half-width in plane units instead (a plane zoomed on its
    centre, such as a PPO update's trust region). An on-policy run's actor landscape carries
    ``json["trust_region"]``: the mean KL from the rollout's policy and the share of clipped
    ratios at every grid point. With
    ``out``, writes landscape.json, landscape.safetensors and the surface and contour figures
    there, as ``rlscape landscape`` does. The result's ``seconds`` says where the time went.
    """
    d = _rlscape.landscape(
        os.fspath(run_dir),
        None if out is None else os.fspath(out),
        net,
        directions,
        int(grid),
        reference,
        int(seed),
        float(margin),
        float(min_half),
        float(epsilon),
        float(rho),
        float(fit_cells),
        precision,
        None if half_width is None else float(half_width),
    )
    j = json.loads(d["json"])
    return Landscape(
        alpha=np.asarray(j["alpha"], dtype=np.float64),
        beta=np.asarray(j["beta"], dtype=np.float64),
        loss=d["loss"],
        center=d["center"],
        delta=d["delta"],
        eta=d["eta"],
        json=j,
        out=None if out is None else os.fspath(out),
        seconds=json.loads(d["seconds"]),
        run=os.fspath(run_dir),
    )


def views(
    run_dir: str | os.PathLike,
    out: str | os.PathLike | None = None,
    window: int = 500,
    saturation: float = 0.98,
) -> dict:
    """The views of the run in ``run_dir`` as a dict (views.json): TD statistics, TD by episode,
    action saturation, the time–TD–actor trajectory and the state–TD map when the run recorded
    what they need, and the last actor's J̃_H when the run has a plant rlscape can step (else
    ``performance`` is None and ``skipped`` says why). With ``out``, writes views.json and the
    figures there, as ``rlscape views`` does.
    """
    return json.loads(
        _rlscape.views(
            os.fspath(run_dir),
            None if out is None else os.fspath(out),
            int(window),
            float(saturation),
        )
    )


def _fs(out):
    return None if out is None else os.fspath(out)




@dataclass
class Hessian:
    """The spectrum of a run's loss at one snapshot (hessian.json, ``json`` in full).

    ``top`` the largest eigenvalues, descending; ``bottom`` the smallest, ascending;
    ``spectrum`` every eigenvalue, descending (the exact method only, else None); ``trace``
    Hutchinson's estimate; ``density_lambda`` and ``density`` the SLQ spectral density on its
    grid. ``seconds``: wall-clock seconds of the extremes, the trace and the density.
    """

    top: np.ndarray
    bottom: np.ndarray
    spectrum: Optional[np.ndarray]
    density_lambda: np.ndarray
    density: np.ndarray
    json: dict = field(repr=False)
    out: Optional[str] = None
    seconds: dict = field(default_factory=dict, repr=False)
    #: the run directory it was computed from
    run: Optional[str] = None

    @property
    def trace(self) -> float:
        return self.json["trace"]

    @property
    def method(self) -> str:
        return self.json["method"]

    def _repr_html_(self) -> str:
        j = self.json
        top = ", ".join(_g(v) for v in self.top[:3])
        return _head("Hessian", f" of the {j['net']} loss, snapshot {j['snapshot']} (step {j['step']})",
                     self.run) + _table([
            ("method", j["method"] + ("" if j["converged"] else " (NOT converged)")),
            ("free parameters", j["free_parameters"]),
            ("λmax", _g(self.top[0] if len(self.top) else None)),
            ("top eigenvalues", top or "–"),
            ("λmin", _g(self.bottom[0] if len(self.bottom) else None)),
            ("trace", _g(j["trace"])),
        ])

    def figure(self):
        """A plotly figure: the extreme eigenvalues by rank (the whole spectrum too, from the
        exact method) and the SLQ density; needs plotly."""
        return _fig.hessian_figure(self)


def hessian(
    run_dir: str | os.PathLike,
    out: str | os.PathLike | None = None,
    net: str = "critic",
    reference: str = "final",
    snapshot: int | None = None,
    top: int = 20,
    bottom: int = 5,
    method: str = "auto",
    max_steps: int | None = None,
    trace_samples: int = 50,
    density_vectors: int = 4,
    density_steps: int = 80,
    seed: int = 0,
) -> Hessian:
    """The Hessian spectrum of the critic match loss (``net="critic"``) or the actor loss
    (``net="actor"``, its critics frozen) of the run in ``run_dir``, as ``rlscape hessian``
    computes it: at ``snapshot`` (default: the reference batch's) on the reference batch
    ``reference`` (``"final"``, ``"step-N"``, ``"episode-N"``); the ``top`` largest and
    ``bottom`` smallest eigenvalues by ``method`` (``"auto"``: the whole Hessian up to 2000
    free parameters, else ``"lanczos"``; ``"exact"``), Lanczos's step limit ``max_steps``,
    Hutchinson's trace from ``trace_samples`` samples, the SLQ density from
    ``density_vectors`` × ``density_steps``; ``seed`` seeds the draws. With ``out``, writes
    hessian.json and the figures there, as the command does.
    """
    d = _rlscape.hessian(
        os.fspath(run_dir), _fs(out), net, reference,
        None if snapshot is None else int(snapshot), int(top), int(bottom), method,
        None if max_steps is None else int(max_steps), int(trace_samples),
        int(density_vectors), int(density_steps), int(seed),
    )
    j = json.loads(d["json"])
    f = lambda v: np.asarray(v, dtype=np.float64)
    return Hessian(
        top=f(j["top"]),
        bottom=f(j["bottom"]),
        spectrum=None if j.get("spectrum") is None else f(j["spectrum"]),
        density_lambda=f(j["density"]["lambda"]),
        density=f(j["density"]["density"]),
        json=j,
        out=_fs(out),
        seconds=d["seconds"],
        run=os.fspath(run_dir),
    )


@dataclass
class Geometry:
    """Plasticity over training (geometry.json, ``json`` in full): per snapshot, for the
    ``critic`` and the ``actor``, the dormant-neuron share, srank, drift from the first
    snapshot and the layers' norms; ``curvature`` the critic match loss's [top, bottom, ratio,
    trace] per snapshot [N, 4], NaN where not computed.
    """

    steps: np.ndarray
    episodes: np.ndarray
    critic_dormant: np.ndarray
    critic_srank: np.ndarray
    critic_drift: np.ndarray
    critic_layer_norms: np.ndarray
    actor_dormant: np.ndarray
    actor_srank: np.ndarray
    actor_drift: np.ndarray
    actor_layer_norms: np.ndarray
    curvature: np.ndarray
    json: dict = field(repr=False)
    out: Optional[str] = None
    #: the run directory it was computed from
    run: Optional[str] = None

    def _repr_html_(self) -> str:
        j = self.json
        return _head("Geometry", f": {len(self.steps)} snapshots on {j['batch_size']} transitions of "
                     f"`{j['reference']}`", self.run) + _table([
            ("critic at the last", f"dormant {100 * self.critic_dormant[-1]:.1f} %, srank {self.critic_srank[-1]}, drift {self.critic_drift[-1]:.3f}"),
            ("actor at the last", f"dormant {100 * self.actor_dormant[-1]:.1f} %, srank {self.actor_srank[-1]}, drift {self.actor_drift[-1]:.3f}"),
        ])

    def figure(self):
        """A plotly figure: dormant share, srank and drift of the critic and the actor per
        snapshot (and the critic's λmax where computed); needs plotly."""
        return _fig.geometry_figure(self)


def geometry(
    run_dir: str | os.PathLike,
    out: str | os.PathLike | None = None,
    reference: str = "final",
    tau: float = 0.025,
    delta: float = 0.01,
    hessian_every: int | None = None,
) -> Geometry:
    """Plasticity over training of the run in ``run_dir``, as ``rlscape geometry`` computes it,
    on the reference batch ``reference``: a neuron is dormant when its mean |activation| is at
    most ``tau`` of its layer's mean; srank keeps the singular values holding 1 − ``delta`` of
    their sum; the critic's curvature at every ``hessian_every`` snapshots (0: none; default:
    every one for a critic of ≤ 20 000 parameters, else 10 across the run). With ``out``,
    writes geometry.csv, geometry.json and the figure there, as the command does.
    """
    j = json.loads(_rlscape.geometry(
        os.fspath(run_dir), _fs(out), reference, float(tau), float(delta),
        None if hessian_every is None else int(hessian_every),
    ))
    f = lambda v: np.asarray(v, dtype=np.float64)
    net = lambda k, name: [m[k] for m in j[name]]
    curv = [[np.nan] * 4 if c is None else [c["top"], c["bottom"], c["ratio"], c["trace"]]
            for c in j["critic_curvature"]]
    return Geometry(
        steps=np.asarray(j["snapshot_steps"], dtype=np.int64),
        episodes=np.asarray(j["snapshot_episodes"], dtype=np.int64),
        critic_dormant=f(net("dormant_ratio", "critic")),
        critic_srank=np.asarray(net("srank", "critic"), dtype=np.int64),
        critic_drift=f(net("drift", "critic")),
        critic_layer_norms=f(net("layer_norms", "critic")),
        actor_dormant=f(net("dormant_ratio", "actor")),
        actor_srank=np.asarray(net("srank", "actor"), dtype=np.int64),
        actor_drift=f(net("drift", "actor")),
        actor_layer_norms=f(net("layer_norms", "actor")),
        curvature=f(curv).reshape(-1, 4),
        json=j,
        out=_fs(out),
        run=os.fspath(run_dir),
    )


@dataclass
class Stability:
    """Every snapshot's closed loop linearised at the target (stability.json, ``json`` in
    full): its ``spectral_radius`` (< 1: locally stabilising), the slowest mode's damping ratio
    and time constant (s), and the policy's J̃_H, per snapshot. A value the JSON holds as null
    (a non-finite one, such as the time constant of a mode that does not decay) is NaN here.
    """

    steps: np.ndarray
    episodes: np.ndarray
    spectral_radius: np.ndarray
    slowest_damping: np.ndarray
    slowest_time_constant: np.ndarray
    j_tilde_h: np.ndarray
    json: dict = field(repr=False)
    out: Optional[str] = None
    #: the run directory it was computed from
    run: Optional[str] = None

    @property
    def first_stabilising(self) -> Optional[int]:
        """The first snapshot whose closed loop is locally stable, or None."""
        k = np.flatnonzero(self.spectral_radius < 1.0)
        return int(k[0]) if len(k) else None

    def _repr_html_(self) -> str:
        k = self.first_stabilising
        return _head("Stability", f": {len(self.steps)} snapshots", self.run) + _table([
            ("spectral radius at the last", _g(self.spectral_radius[-1])),
            ("slowest mode at the last", f"ζ {self.slowest_damping[-1]:.3f}, τ {self.slowest_time_constant[-1]:.3f} s"),
            ("J̃_H at the last", _g(self.j_tilde_h[-1])),
            ("locally stabilising", "never" if k is None else f"first at snapshot {k} (episode {self.episodes[k]})"),
        ])

    def figure(self):
        """A plotly figure: the spectral radius per snapshot against 1, and J̃_H; needs plotly."""
        return _fig.stability_figure(self)


def _none_nan(v):
    # serde writes a non-finite f64 as null
    return np.nan if v is None else v


def stability(
    run_dir: str | os.PathLike,
    out: str | os.PathLike | None = None,
    landscape: list | tuple = (),
) -> Stability:
    """The closed-loop stability of every snapshot of the run in ``run_dir`` (its plant
    linearised at the target under the snapshot's actor), as ``rlscape stability`` computes it.
    With ``out``, writes stability.json, stability.csv and the figure there, as the command
    does, drawing the indices of the landscape directories in ``landscape`` beside the
    spectral radius.
    """
    j = json.loads(_rlscape.stability(os.fspath(run_dir), _fs(out),
                                      [os.fspath(p) for p in landscape]))
    f = lambda k: np.asarray([_none_nan(s[k]) for s in j["snapshots"]], dtype=np.float64)
    return Stability(
        steps=np.asarray(j["snapshot_steps"], dtype=np.int64),
        episodes=np.asarray(j["snapshot_episodes"], dtype=np.int64),
        spectral_radius=f("spectral_radius"),
        slowest_damping=f("slowest_damping"),
        slowest_time_constant=f("slowest_time_constant"),
        j_tilde_h=np.asarray([_none_nan(v) for v in j["j_tilde_h"]], dtype=np.float64),
        json=j,
        out=_fs(out),
        run=os.fspath(run_dir),
    )


@dataclass
class Robustness:
    """The final policy flown on perturbed spacecraft (robustness.json, ``json`` in full):
    ``sizes`` the perturbation sizes in per cent, per size the median J̃_H and the share of
    plants stabilised; per size and plant (robustness.safetensors) the ``inertia`` flown
    [S, N, 3, 3], ``j_tilde_h`` and ``success`` [S, N].
    """

    sizes: np.ndarray
    j_tilde_h_median: np.ndarray
    success_rate: np.ndarray
    inertia: np.ndarray
    j_tilde_h: np.ndarray
    success: np.ndarray
    json: dict = field(repr=False)
    out: Optional[str] = None
    #: the run directory it was computed from
    run: Optional[str] = None

    def _repr_html_(self) -> str:
        rows = [(f"±{s:g} %", f"J̃_H median {m:.4f}, {100 * r:.0f} % stabilised")
                for s, m, r in zip(self.sizes, self.j_tilde_h_median, self.success_rate)]
        return _head("Robustness", f": {self.json['plants']} plants a size", self.run) + _table(rows)

    def figure(self):
        """A plotly figure: every plant's J̃_H at each perturbation size with the median, and the
        share stabilised; needs plotly."""
        return _fig.robustness_figure(self)


def robustness(
    run_dir: str | os.PathLike,
    out: str | os.PathLike | None = None,
    plants: int = 256,
    sizes=(0, 5, 10, 20, 40),
    attitude: float = 0.0,
    horizon: int | None = None,
    seed: int = 0,
) -> Robustness:
    """The final policy of the spacecraft run in ``run_dir`` flown on ``plants`` plants at
    each perturbation size in ``sizes`` (per cent of each principal moment, each below 100;
    axes turned up to that share of 90°), initial attitudes turned up to ``attitude`` degrees,
    ``horizon`` steps an episode (default: the plant's), as ``rlscape robustness`` computes it.
    With ``out``, writes robustness.json, robustness.safetensors and the figure there, as the
    command does.
    """
    d = _rlscape.robustness(
        os.fspath(run_dir), _fs(out), int(plants), [float(s) for s in sizes], float(attitude),
        None if horizon is None else int(horizon), int(seed),
    )
    j = json.loads(d["json"])
    f = lambda k: np.asarray([_none_nan(s[k]) for s in j["sizes"]], dtype=np.float64)
    return Robustness(
        sizes=f("size_percent"),
        j_tilde_h_median=f("j_tilde_h_median"),
        success_rate=f("success_rate"),
        inertia=d["inertia"],
        j_tilde_h=d["j_tilde_h"],
        success=d["success"],
        json=j,
        out=_fs(out),
        run=os.fspath(run_dir),
    )
