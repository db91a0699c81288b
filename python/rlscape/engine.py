"""The whole-run commands from Python: ``report`` (the offline page) and ``sweep`` (a plan of
runs), computed by the same Rust code as ``rlscape report`` and ``rlscape sweep``, so the files
they write are the command's. Ctrl-C stops a sweep as it stops the command: the runs in flight
are marked interrupted, ``resume=True`` finishes it, and KeyboardInterrupt is raised."""

from __future__ import annotations

import csv
import html
import json
import os
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from . import _rlscape
from . import figures as _fig
from .analyses import _g, _head, _span, _table


@dataclass
class Report:
    """``rlscape report``'s page: ``page`` is report.html, ``movies`` the GIFs written."""

    page: str
    movies: list
    runs: list

    def _repr_html_(self) -> str:
        link = f"<a href='{html.escape(self.page)}' target='_blank'>{html.escape(self.page)}</a>"
        return _head("rlscape report", f": {len(self.runs)} runs, {len(self.movies)} movies") + f"<br>{link}"

    def figure(self):
        """The page is plotly already: open ``page`` in a browser (offline, plotly.js beside it)."""
        raise TypeError(f"a report is a page of figures already; open {self.page} in a browser")


def report(runs: str | os.PathLike | Sequence[str | os.PathLike], out: Optional[str | os.PathLike] = None,
           grid: Optional[int] = None, gif: bool = False) -> Report:
    """The offline page of ``runs`` side by side in ``out``, as ``rlscape report RUNS --out OUT``
    writes it (report.html and plotly.min.js; with ``gif`` each run's landscape movie as
    movie-K.gif; ``grid`` points an axis, 51 by default). One sweep directory instead gives its
    sweep page, as ``rlscape report SWEEP_DIR`` writes it: sweep.html, each run's own page
    runs/ID.html (``movies`` lists them) and plotly.min.js, in ``out`` or SWEEP_DIR/report.
    plotly.js comes from ``$RLSCAPE_PLOTLY``, else npm, once."""
    if isinstance(runs, (str, os.PathLike)):
        runs = [runs]
    runs = [os.fspath(r) for r in runs]
    movies, page = _rlscape.report(runs, None if out is None else os.fspath(out), grid, bool(gif))
    return Report(page=os.fspath(page), movies=[os.fspath(m) for m in movies], runs=runs)


def _number(v: str):
    try:
        return float(v) if v != "" else float("nan")
    except ValueError:
        return None


@dataclass
class Sweep:
    """A finished sweep: ``table`` is sweep.csv by column (numbers as float arrays, NaN where a
    run has none; text as lists), ``json`` sweep.json, ``stats`` stats.md's text."""

    out: str
    table: dict
    json: dict = field(repr=False)
    stats: str = field(repr=False, default="")

    @property
    def ids(self) -> list:
        return list(self.table.get("id", []))

    def _repr_html_(self) -> str:
        j = self.table.get("j_tilde_h")
        rows = [("runs", len(self.ids)), ("directory", self.out)]
        if isinstance(j, np.ndarray):
            rows.append(("J̃_H over the runs", _span(j)))
            rows.append(("median J̃_H", _g(float(np.nanmedian(j))) if np.isfinite(j).any() else "–"))
        return _head("rlscape sweep", f": {len(self.ids)} runs") + _table(rows)

    def figure(self, column: str = "j_tilde_h"):
        """A strip of ``column`` (a numeric column of sweep.csv) per run, grouped by the runs'
        configuration and factor levels (the id without its seed); needs plotly."""
        return _fig.sweep_figure(self, column)


def sweep(plan: str | os.PathLike, out: str | os.PathLike, jobs: Optional[int] = None, shard: Optional[str] = None,
          resume: bool = False) -> Optional[Sweep]:
    """Run the plan at ``plan`` into ``out`` as ``rlscape sweep PLAN --out OUT`` does (every run
    trained and analysed in parallel over ``jobs`` cores, ``shard="i/n"`` for one shard of an
    array), and return the merged results once every run of the plan is in (None for a shard
    that leaves runs to others)."""
    try:
        _rlscape.sweep(os.fspath(plan), os.fspath(out), jobs, shard, bool(resume))
    except KeyboardInterrupt as e:
        if not str(e):
            raise
        raise KeyboardInterrupt(f"{e} (from Python: rlscape.sweep(..., resume=True))") from None
    return load_sweep(out) if os.path.exists(os.path.join(out, "sweep.csv")) else None


def load_sweep(out: str | os.PathLike) -> Sweep:
    """The merged results of the finished sweep in ``out``."""
    out = os.fspath(out)
    with open(os.path.join(out, "sweep.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    table: dict = {}
    for k in rows[0].keys() if rows else []:
        vals = [r[k] for r in rows]
        nums = [_number(v) for v in vals]
        table[k] = np.asarray(nums, dtype=np.float64) if all(n is not None for n in nums) else vals
    with open(os.path.join(out, "sweep.json")) as f:
        j = json.load(f)
    stats = ""
    if os.path.exists(os.path.join(out, "stats.md")):
        with open(os.path.join(out, "stats.md")) as f:
            stats = f.read()
    return Sweep(out=out, table=table, json=j, stats=stats)
