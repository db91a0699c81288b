"""Landscapes and views of a run, computed by rlscape's Rust crates."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import _rlscape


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
