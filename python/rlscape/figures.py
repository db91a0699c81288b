"""The ``.figure()`` of every result: a plotly figure of its arrays, for a notebook.

plotly is optional (``pip install plotly``, or the package's ``notebook`` extra); numpy stays the
only requirement. Each function takes a result and draws its arrays as they are, unresampled: a
plane's loss or return ``[i, j]`` at (``alpha[i]``, ``beta[j]``) is drawn with α across (x) and
β up (y), as rlscape's own contour figures draw it, so the contour's ``z`` is the grid
transposed; the trajectory starts at a green dot and ends at a red triangle, as there.
"""

from __future__ import annotations

import numpy as np

MISSING = "figure(): install plotly (pip install plotly) to draw rlscape's results in a notebook"

START, END = "rgb(40,170,60)", "rgb(220,30,30)"
SIZE = dict(width=720, height=480)


def _plotly():
    """plotly's ``graph_objects`` and ``make_subplots``, or an ImportError saying how to get them."""
    try:
        import plotly.graph_objects as go
        from plotly.subplots import make_subplots
    except ImportError as e:
        raise ImportError(MISSING) from e
    return go, make_subplots


def _title(what: str, run) -> str:
    return what if run is None else f"{what} — {run}"


def _plane(go, z, alpha, beta, trajectory, z_name, title):
    """A contour of ``z[i, j]`` at (alpha[i], beta[j]), α on x, with the trajectory on it."""
    fig = go.Figure()
    fig.add_trace(go.Contour(
        x=np.asarray(alpha), y=np.asarray(beta), z=np.asarray(z).T, name=z_name,
        colorscale="Viridis", colorbar=dict(title=dict(text=z_name)),
        contours=dict(coloring="heatmap", showlabels=False),
    ))
    t = np.asarray(trajectory, dtype=np.float64).reshape(-1, 2)
    if len(t):
        fig.add_trace(go.Scatter(x=t[:, 0], y=t[:, 1], mode="lines+markers", name="trajectory",
                                 line=dict(color="white", width=2),
                                 marker=dict(size=5, color="white", line=dict(color="black", width=1))))
        fig.add_trace(go.Scatter(x=t[:1, 0], y=t[:1, 1], mode="markers", name="start",
                                 marker=dict(size=12, color=START, symbol="circle",
                                             line=dict(color="black", width=1))))
        if len(t) >= 2:
            fig.add_trace(go.Scatter(x=t[-1:, 0], y=t[-1:, 1], mode="markers", name="end",
                                     marker=dict(size=13, color=END, symbol="triangle-up",
                                                 line=dict(color="black", width=1))))
    fig.update_layout(title=title, xaxis_title="α (δ direction)", yaxis_title="β (η direction)",
                      legend=dict(orientation="h", y=-0.18), **SIZE)
    return fig


def _directions(j: dict) -> str:
    d = j.get("directions", "")
    ev = j.get("explained_variance") or []
    if d == "pca" and len(ev) >= 2:
        return f"PCA plane (PC1 {100 * ev[0]:.1f} %, PC2 {100 * ev[1]:.1f} %)"
    return f"{d} plane"


def landscape_figure(l):
    go, _ = _plotly()
    j = l.json
    what = f"{j['net'].capitalize()} loss, {_directions(j)}"
    return _plane(go, l.loss, l.alpha, l.beta, l.trajectory, f"{j['net']} loss", _title(what, l.run))


def surface_figure(s):
    go, _ = _plotly()
    what = f"Mean return over {len(s.seeds)} episodes, {s.directions} plane"
    return _plane(go, s.mean_return, s.alpha, s.beta, s.trajectory, "mean return", _title(what, s.run))


def plant_surface_figure(s):
    go, _ = _plotly()
    j = s.json
    what = f"Mean return over {j['episodes']} episodes, {j['directions']} plane"
    return _plane(go, s.mean_return, s.alpha, s.beta, s.trajectory, "mean return", _title(what, s.run))


def scan_figure(s):
    """The return over (step size across, snapshot's episode up), the cliffs as crosses."""
    go, _ = _plotly()
    ep = s.snapshot_episodes
    fig = go.Figure(go.Heatmap(x=np.asarray(s.steps), y=ep, z=np.asarray(s.mean_return), colorscale="Viridis",
                               colorbar=dict(title=dict(text="mean return")), name="mean return"))
    if s.cliffs:
        k, j = np.asarray(s.cliffs).T
        fig.add_trace(go.Scatter(x=np.asarray(s.steps)[j], y=ep[k], mode="markers", name="cliff",
                                 marker=dict(symbol="x", size=10, color=END, line=dict(width=1))))
    fig.update_layout(title=_title("Return along each snapshot's descent direction", s.run),
                      xaxis_title="step size s (filter-normalised direction)", yaxis_title="snapshot (episode)",
                      **SIZE)
    return fig


def sweep_figure(s, column):
    go, _ = _plotly()
    v = s.table.get(column)
    if not isinstance(v, np.ndarray):
        numeric = [k for k, c in s.table.items() if isinstance(c, np.ndarray)]
        raise ValueError(f"column = {column!r}: use a numeric column of sweep.csv ({', '.join(numeric)})")
    ids = s.ids
    group = [i.rsplit(".seed", 1)[0] for i in ids]
    fig = go.Figure()
    for g in dict.fromkeys(group):
        k = [n for n, x in enumerate(group) if x == g]
        fig.add_trace(go.Box(y=v[k], name=g, boxpoints="all", jitter=0.3, text=[ids[n] for n in k]))
    fig.update_layout(title=_title(f"{column} by configuration and level", s.out), yaxis_title=column,
                      showlegend=False, **SIZE)
    return fig


def hessian_figure(h):
    """Left, the extreme eigenvalues by rank k (1 = the largest, P = the smallest of the P free
    parameters) and, from the exact method, the whole spectrum; right, the SLQ density."""
    go, make_subplots = _plotly()
    j = h.json
    p = int(j["free_parameters"])
    fig = make_subplots(rows=1, cols=2, subplot_titles=("eigenvalues by rank", "spectral density (SLQ)"))
    if h.spectrum is not None:
        fig.add_trace(go.Scatter(x=np.arange(1, len(h.spectrum) + 1), y=h.spectrum, mode="lines",
                                 name="spectrum", line=dict(color="lightgray")), row=1, col=1)
    fig.add_trace(go.Scatter(x=np.arange(1, len(h.top) + 1), y=h.top, mode="markers", name="top",
                             marker=dict(color="rgb(31,119,180)")), row=1, col=1)
    fig.add_trace(go.Scatter(x=p - np.arange(len(h.bottom)), y=h.bottom, mode="markers", name="bottom",
                             marker=dict(color="rgb(214,39,40)")), row=1, col=1)
    fig.add_trace(go.Scatter(x=h.density_lambda, y=h.density, mode="lines", name="density",
                             line=dict(color="black")), row=1, col=2)
    fig.update_xaxes(title_text="rank k (1 = largest)", row=1, col=1)
    fig.update_yaxes(title_text="eigenvalue λ_k", row=1, col=1)
    fig.update_xaxes(title_text="eigenvalue λ", row=1, col=2)
    fig.update_yaxes(title_text="density", row=1, col=2)
    what = f"Hessian of the {j['net']} loss, snapshot {j['snapshot']} (step {j['step']}), {j['method']}"
    fig.update_layout(title=_title(what, h.run), **SIZE)
    return fig


def geometry_figure(g):
    """Per snapshot (x: training step): dormant share, srank, drift from the first snapshot, for
    the critic and the actor; the critic's largest Hessian eigenvalue where computed."""
    go, make_subplots = _plotly()
    curv = np.isfinite(g.curvature[:, 0]).any() if len(g.curvature) else False
    rows = [("dormant share", "critic_dormant", "actor_dormant"),
            ("srank", "critic_srank", "actor_srank"),
            ("drift ‖w − w₀‖", "critic_drift", "actor_drift")]
    n = len(rows) + bool(curv)
    fig = make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.04)
    for r, (label, c, a) in enumerate(rows, start=1):
        for name, key, colour in (("critic", c, "rgb(31,119,180)"), ("actor", a, "rgb(255,127,14)")):
            fig.add_trace(go.Scatter(x=g.steps, y=getattr(g, key), mode="lines+markers", name=name,
                                     legendgroup=name, showlegend=r == 1, line=dict(color=colour)),
                          row=r, col=1)
        fig.update_yaxes(title_text=label, row=r, col=1)
    if curv:
        fig.add_trace(go.Scatter(x=g.steps, y=g.curvature[:, 0], mode="markers", name="critic λmax",
                                 marker=dict(color="black")), row=n, col=1)
        fig.update_yaxes(title_text="critic λmax", row=n, col=1)
    fig.update_xaxes(title_text="training step", row=n, col=1)
    fig.update_layout(title=_title("Plasticity per snapshot", g.run), width=720, height=180 * n + 120)
    return fig


def stability_figure(s):
    """Per snapshot (x: training step): the closed loop's spectral radius against 1 (below:
    locally stabilising) and the policy's J̃_H."""
    go, make_subplots = _plotly()
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.06)
    fig.add_trace(go.Scatter(x=s.steps, y=s.spectral_radius, mode="lines+markers", name="spectral radius"),
                  row=1, col=1)
    fig.add_hline(y=1.0, line=dict(color="gray", dash="dash"), row=1, col=1)
    fig.add_trace(go.Scatter(x=s.steps, y=s.j_tilde_h, mode="lines+markers", name="J̃_H"), row=2, col=1)
    fig.update_yaxes(title_text="spectral radius (< 1: stable)", row=1, col=1)
    fig.update_yaxes(title_text="J̃_H", row=2, col=1)
    fig.update_xaxes(title_text="training step", row=2, col=1)
    fig.update_layout(title=_title("Closed-loop stability per snapshot", s.run), **SIZE)
    return fig


def robustness_figure(r):
    """Left, every plant's J̃_H at each perturbation size with the median; right, the share of
    plants stabilised at each size."""
    go, make_subplots = _plotly()
    s, n = r.j_tilde_h.shape if r.j_tilde_h.ndim == 2 else (len(r.sizes), 0)
    fig = make_subplots(rows=1, cols=2, subplot_titles=("J̃_H of every plant", "plants stabilised"))
    fig.add_trace(go.Scatter(x=np.repeat(r.sizes, n), y=np.asarray(r.j_tilde_h, dtype=np.float64).ravel(),
                             mode="markers", name="plant", marker=dict(size=5, opacity=0.5)), row=1, col=1)
    fig.add_trace(go.Scatter(x=r.sizes, y=r.j_tilde_h_median, mode="lines+markers", name="median",
                             line=dict(color="black")), row=1, col=1)
    fig.add_trace(go.Bar(x=r.sizes, y=100 * r.success_rate, name="stabilised"), row=1, col=2)
    for c in (1, 2):
        fig.update_xaxes(title_text="perturbation size (%)", row=1, col=c)
    fig.update_yaxes(title_text="J̃_H", row=1, col=1)
    fig.update_yaxes(title_text="plants stabilised (%)", range=[0, 100], row=1, col=2)
    fig.update_layout(title=_title(f"Robustness over {r.json['plants']} plants a size", r.run), **SIZE)
    return fig


def run_figure(run):
    """The learning curve: each episode's return (episodes.csv), failed episodes marked."""
    go, _ = _plotly()
    e = run.episodes
    ep = np.asarray(e.get("episode", []))
    ret = np.asarray(e.get("return", []), dtype=np.float64)
    fig = go.Figure()
    fig.add_trace(go.Scatter(x=ep, y=ret, mode="lines+markers", name="return", marker=dict(size=4)))
    failed = np.asarray(e.get("failed", np.zeros(len(ep))), dtype=bool)
    if failed.any():
        fig.add_trace(go.Scatter(x=ep[failed], y=ret[failed], mode="markers", name="failed (terminated)",
                                 marker=dict(symbol="x", color=END, size=7)))
    signal = run.analysis.get("signal", "reward")
    what = f"Learning curve: {run.manifest.get('algorithm', '?')} on {_plant(run.manifest)}"
    fig.update_layout(title=_title(what, run.dir), xaxis_title="episode",
                      yaxis_title="episode return" + (" (total cost)" if signal == "cost" else ""), **SIZE)
    return fig


def _plant(m: dict) -> str:
    p = m.get("plant")
    if isinstance(p, dict):
        return str(p.get("name") or p.get("kind") or p.get("id") or "?")
    return str(p if p is not None else "?")
