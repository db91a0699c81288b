"""rlscape: loss landscapes, trajectories and indices that explain actor-critic runs.

Read a run (``load_run``), build its critic or actor loss landscape (``landscape``) and its views
(``views``) and, on any Gymnasium environment, its return surface (``surface``) — of runs written by ``rlscape train``, by ``rlscape.Recorder`` from a hand-written
PyTorch loop, or by ``rlscape.sb3.RlscapeCallback`` from Stable-Baselines3. Every computation is
rlscape's Rust code (the ``_rlscape`` extension module); numpy is the only requirement, torch and
Stable-Baselines3 are needed only to record.
"""

from ._rlscape import FORMAT, __version__
from .analyses import Landscape, landscape, views
from .recorder import Recorder
from .runs import Run, load_run
from .specs import mlp_spec, spec_from_module
from .surfaces import GymSurface, surface

__all__ = [
    "FORMAT",
    "GymSurface",
    "Landscape",
    "Recorder",
    "Run",
    "__version__",
    "landscape",
    "load_run",
    "mlp_spec",
    "spec_from_module",
    "surface",
    "views",
]
