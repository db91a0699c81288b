"""Reading a run directory (format rlscape-run/3, /2 or /1) into numpy."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Dict, Optional

import numpy as np

from . import _rlscape
from . import figures as _fig
from .analyses import _g, _head, _table

Arrays = Dict[str, np.ndarray]


@dataclass
class Run:
    """A run as its files hold it.

    ``manifest`` is run.json (for a /1 run with the analysis section its trainer implied);
    ``snapshots`` maps each snapshot tensor name (``critic``, ``actor``, ``critic2``, ...) to an
    ``[N, P]`` array (``log_alpha`` to ``[N]``), cut to the rows the manifest vouches for;
    ``step`` and ``episode`` give each snapshot's training step and episode; ``references``
    maps each reference batch label to its tensors; ``trace`` holds the optional trace;
    ``steps`` and ``episodes`` are the columns of the step log (steps.zst; a /2 run's steps.csv) and episodes.csv (``steps["action"]``
    is ``[T, m]``). Arrays keep their stored type: float32 for a run whose networks computed in
    f32, float64 otherwise.
    """

    dir: str
    manifest: dict
    snapshots: Arrays
    step: np.ndarray
    episode: np.ndarray
    references: Dict[str, Arrays]
    trace: Optional[Arrays]
    steps: Arrays
    episodes: Arrays

    @property
    def analysis(self) -> dict:
        """The analysis section: networks, snapshot roles, γ, action space, the losses."""
        return self.manifest["analysis"]

    @property
    def status(self) -> str:
        """running, complete, diverged or interrupted (a run whose writer died reads so)."""
        return self.manifest["status"]

    def _repr_html_(self) -> str:
        m = self.manifest
        ret = np.asarray(self.episodes.get("return", []), dtype=np.float64)
        return _head("Run", f": {m.get('algorithm', '?')} on {_fig._plant(m)}, {self.status}, "
                     f"format {m.get('format', '?')}", self.dir) + _table([
            ("snapshots", f"{len(self.step)} (steps {self.step[0]}–{self.step[-1]})" if len(self.step) else 0),
            ("steps logged", len(self.steps.get("step", []))),
            ("episodes", len(ret)),
            ("last episode's return", _g(ret[-1]) if len(ret) else "–"),
            ("signal", self.analysis.get("signal", "?")),
        ])

    def figure(self):
        """A plotly figure of the learning curve: each episode's return (episodes.csv), failed
        episodes marked; needs plotly."""
        return _fig.run_figure(self)

    def role(self, role: str) -> np.ndarray:
        """The snapshots of ``role`` (``critic``, ``critic2``, ``critic-target``, ``actor``, ...)."""
        for name, r in self.analysis["snapshots"].items():
            if r == role:
                return self.snapshots[name]
        raise KeyError(f"the run has no snapshot tensor with role {role!r}")


def load_run(dir: str | os.PathLike) -> Run:
    """Read the run in ``dir``: the manifest and every tensor and log column as numpy arrays.

    Raises ``ValueError`` (naming the file and what is wrong) for a directory that holds no
    complete run, ``OSError`` when a file cannot be read.
    """
    d = _rlscape.load_run(os.fspath(dir))
    snaps = d["snapshots"]
    step = snaps.pop("step")
    episode = snaps.pop("episode")
    return Run(
        dir=os.fspath(dir),
        manifest=json.loads(d["manifest"]),
        snapshots=snaps,
        step=step,
        episode=episode,
        references=d["references"],
        trace=d["trace"],
        steps=d["steps"],
        episodes=d["episodes"],
    )
