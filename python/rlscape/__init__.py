"""rlscape: loss landscapes, trajectories and indices that explain actor-critic runs.

Read a run (``load_run``), build its critic or actor loss landscape (``landscape``), its views
(``views``), its Hessian spectrum (``hessian``), plasticity (``geometry``), closed-loop stability
(``stability``) and robustness over plants (``robustness``) — of runs written by ``rlscape
train``, by ``rlscape.Recorder`` from a hand-written PyTorch loop, or by
``rlscape.sb3.RlscapeCallback`` from Stable-Baselines3; and, on any Gymnasium environment, its
return surface (``surface``) and cliff scan (``scan``), on rlscape's plants too; the offline page
(``report``) and sweeps of a plan (``sweep``, ``load_sweep``). Every computation is
rlscape's Rust code (the ``_rlscape`` extension module); numpy is the only requirement, torch and
Stable-Baselines3 are needed only to record.
"""

from ._rlscape import FORMAT, __version__
from .analyses import (
    Geometry,
    Hessian,
    Landscape,
    Robustness,
    Stability,
    geometry,
    hessian,
    landscape,
    robustness,
    stability,
    views,
)
from .recorder import Recorder
from .runs import Run, load_run
from .specs import mlp_spec, spec_from_module
from .engine import Report, Sweep, load_sweep, report, sweep
from .surfaces import GymSurface, Scan, Surface, scan, surface

__all__ = [
    "FORMAT",
    "Geometry",
    "GymSurface",
    "Hessian",
    "Landscape",
    "Recorder",
    "Robustness",
    "Report",
    "Run",
    "Scan",
    "Stability",
    "Surface",
    "Sweep",
    "__version__",
    "geometry",
    "hessian",
    "landscape",
    "load_run",
    "load_sweep",
    "mlp_spec",
    "report",
    "robustness",
    "scan",
    "spec_from_module",
    "stability",
    "surface",
    "sweep",
    "views",
]
