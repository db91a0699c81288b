"""Top-k Hessian eigenvalues of an rlscape run's critic match loss by two published PyTorch tools,
to set beside rlscape's own Lanczos.

    python benches/peers/torch_hessian.py RUN --top K [--reference final] [--snapshot K]
        [--tools eigenthings,pyhessian] [--out FILE.json] [--tol 1e-6] [--seed 0]
        [--pyhessian-max-iter 1000] [--pyhessian-tol 1e-8] [--pyhessian-exact-norm] [--dense]

Needs torch, safetensors, numpy and the two tools, pinned in python/requirements-test.txt
(`pip install hessian-eigenthings==1.0.0a5 pyhessian==0.1`).

The loss, written in torch from the run's files (docs/run-format.md), in float64 on the CPU:
    L(w) = c · Σ_{i ∈ critic_loss.critics} mean_b (output_scale · σ_out(Q_i(x_b; w_i)) − y_b)²
with x_b = concat(state_b, action_b) and y_b the reference batch's stored td_targets. The listed
critics' parameters sit side by side (the Hessian is block-diagonal). A network without biases
(`bias: false`) has zero bias slots in the run's vectors; they are left out of the parameters.
The snapshot is the last row the manifest vouches for (index N−1) unless `--snapshot K`.

The tools:
  eigenthings  hessian_eigenthings.HessianOperator(model, [(x, y)], loss_fn) (exact
               double-backward HVPs) and hessian_eigenthings.lanczos(op, k=K, max_iter=m, tol=tol,
               reorthogonalize=True, which="LA", seed=0): one Lanczos run of m steps from a seeded
               start, Ritz pairs of the tridiagonal. It has no restarts, so from m = 4K + 40 we
               rerun with 1.5 times the steps (same start) until every one of the top K reports a
               Ritz residual ‖Hv − θv‖ below tol·|θ| (tol 1e-6 by default: each Ritz value θ is
               then within 1e-6 relative of an eigenvalue of H, and in practice far closer, the
               error going as residual²/gap). The model and data are float64 on the CPU, so its
               vectors are too; no workaround is needed.
  pyhessian    pyhessian.hessian(model, criterion, data=(x, y), cuda=False).eigenvalues(
               maxIter=..., tol=..., top_n=K): power iteration, deflated by projecting out the
               eigenvectors already found, stopped per eigenvalue when two successive Rayleigh
               quotients differ by < tol relative, or after maxIter HVPs. It finds eigenvalues in
               order of magnitude, not algebraically (a negative one larger in magnitude than the
               K-th positive one is among its K), and a ±λ pair of nearly equal magnitude never
               settles; we sort what it returns in descending order. Its start vectors are seeded
               by torch.manual_seed(seed).
               Workarounds, none of which modifies the installed files: cuda=False (its own switch)
               keeps it on the CPU. It draws each start vector by torch.randn(p.size()) in the
               default dtype, float32; torch 2.15's autograd casts a float32 grad_outputs to the
               float64 gradients, so that works, but the first deflation would then be done in
               place in float32, so the call runs under torch.set_default_dtype(torch.float64)
               (restored after). Its normalisation divides by ‖v‖ + 1e-6, which biases every
               Rayleigh quotient by −2e-6 relative; that is the tool as published and is kept,
               unless --pyhessian-exact-norm swaps its `normalization` for v/‖v‖ during the call
               (pyhessian.utils.normalization and pyhessian.hessian's imported name, restored
               after). To count its HVPs, pyhessian.hessian's `hessian_vector_product` name is
               wrapped by a counter during the call (restored after).
"""
import argparse
import contextlib
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import torch
from safetensors.numpy import load_file
from torch import nn

DT = torch.float64

ACT = {
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "identity": nn.Identity,
}


class Bipolar(nn.Module):
    """rlscape's `bipolar` activation, tanh(z/2)."""

    def forward(self, z):
        return torch.tanh(z / 2)


def activation(name):
    if name == "bipolar":
        return Bipolar()
    if name not in ACT:
        raise ValueError(f"unknown activation {name!r}")
    return ACT[name]()


class Scaled(nn.Module):
    def __init__(self, scale):
        super().__init__()
        self.scale = float(scale)

    def forward(self, z):
        return self.scale * z


class Critics(nn.Module):
    """The listed critics side by side: x [B, n+m] -> [B, number of critics]."""

    def __init__(self, nets):
        super().__init__()
        self.nets = nn.ModuleList(nets)

    def forward(self, x):
        return torch.cat([net(x) for net in self.nets], dim=1)


def build_net(spec, row):
    """An nn.Sequential of the spec holding the flat parameter vector `row` (float64)."""
    layers, bias = spec["layers"], bool(spec["bias"])
    mods, at = [], 0
    for i, (n_in, n_out) in enumerate(zip(layers[:-1], layers[1:])):
        lin = nn.Linear(n_in, n_out, bias=bias, dtype=DT)
        W = row[at:at + n_out * n_in].reshape(n_out, n_in)
        at += n_out * n_in
        b = row[at:at + n_out]
        at += n_out
        with torch.no_grad():
            lin.weight.copy_(torch.from_numpy(W))
            if bias:
                lin.bias.copy_(torch.from_numpy(b))
            elif np.any(b != 0):
                raise ValueError(f"bias: false, yet layer {i}'s bias slots are not zero")
        mods.append(lin)
        last = i == len(layers) - 2
        mods.append(activation(spec["output_activation"] if last else spec["hidden_activation"]))
    if at != row.shape[0]:
        raise ValueError(f"the spec has {at} parameters, the snapshot row {row.shape[0]}")
    mods.append(Scaled(spec["output_scale"]))
    return nn.Sequential(*mods)


def read_snapshots(run, manifest, n, width):
    """The snapshot tensors `width` names (tensor name -> row length; step and episode are 1),
    n rows each: from snapshots.safetensors, or while a run is being written (or was killed)
    from its appended raw files snapshots/NAME.f32|f64|i64, which may hold rows beyond the
    manifest's n (docs/run-format.md)."""
    width = {"step": 1, "episode": 1, **width}
    if not manifest.get("appending"):
        st = load_file(str(run / "snapshots.safetensors"))
        return {k: st[k][:n] for k in width}
    out = {}
    for k, w in width.items():
        for ext, dt in ((".f32", "<f4"), (".f64", "<f8"), (".i64", "<i8")):
            f = run / "snapshots" / (k + ext)
            if f.exists():
                v = np.fromfile(f, dtype=dt)[: n * w]
                out[k] = v if k in ("step", "episode") else v.reshape(n, w)
    return out


class Problem:
    """The critic match loss of a run at one snapshot: `model(x)` and `criterion(out, y)`."""

    def __init__(self, run, reference="final", snapshot=None):
        run = Path(run)
        m = json.loads((run / "run.json").read_text())
        a = m["analysis"]
        spec = a["networks"]["critic"]
        cl = a["critic_loss"]
        if cl.get("targets", "td_targets") != "td_targets":
            raise ValueError(f"critic_loss.targets {cl['targets']!r}: only td_targets is known")
        self.coefficient = float(cl["coefficient"])
        self.roles = list(cl["critics"])
        # analysis.snapshots maps tensor name -> role
        tensor_of = {role: name for name, role in a["snapshots"].items()}
        n = int(m["snapshots"])
        layers = spec["layers"]
        width = sum(o * i + o for i, o in zip(layers[:-1], layers[1:]))
        snaps = read_snapshots(run, m, n, {tensor_of.get(r, r): width for r in self.roles})
        k = n - 1 if snapshot is None else int(snapshot)
        if not 0 <= k < n:
            raise ValueError(f"--snapshot {k}: the run has snapshots 0..{n - 1}")
        self.snapshot = k
        self.step, self.episode = int(snaps["step"][k]), int(snaps["episode"][k])
        ref = load_file(str(run / "reference" / f"{reference}.safetensors"))
        self.reference = reference
        # the snapshot the reference batch names (by step or episode), for a note when it differs
        named = [(key, int(ref[key][0])) for key in ("step", "episode") if ref.get(key) is not None and ref[key].size]
        self.reference_names = named[0] if named else None
        if self.reference_names:
            key, v = self.reference_names
            if int(snaps[key][k]) != v:
                print(f"note: reference {reference!r} names {key} {v}; snapshot {k} is {key} "
                      f"{int(snaps[key][k])} (pick another with --snapshot)", file=sys.stderr)
        nets = []
        for role in self.roles:
            row = snaps[tensor_of.get(role, role)][k].astype(np.float64)
            nets.append(build_net(spec, row))
        self.model = Critics(nets)
        self.x = torch.from_numpy(np.concatenate([ref["states"], ref["actions"]], axis=1).astype(np.float64))
        self.y = torch.from_numpy(ref["td_targets"].astype(np.float64))
        self.parameters = sum(p.numel() for p in self.model.parameters())

    def criterion(self, out, y):
        return self.coefficient * ((out - y[:, None]) ** 2).mean(dim=0).sum()

    def loss_fn(self, model, batch):
        """hessian_eigenthings' loss_fn(model, batch) form."""
        x, y = batch
        return self.criterion(model(x), y)

    def dense_eigenvalues(self):
        """Every eigenvalue, ascending, by torch.autograd.functional.hessian and eigvalsh (small
        networks only: the Hessian is P × P)."""
        names = [n for n, _ in self.model.named_parameters()]
        shapes = [p.shape for p in self.model.parameters()]
        w0 = torch.cat([p.detach().reshape(-1) for p in self.model.parameters()])

        def loss(w):
            ps, at = {}, 0
            for name, s in zip(names, shapes):
                ps[name] = w[at:at + s.numel()].reshape(s)
                at += s.numel()
            out = torch.func.functional_call(self.model, ps, (self.x,))
            return self.criterion(out, self.y)

        H = torch.autograd.functional.hessian(loss, w0)
        return torch.linalg.eigvalsh(H)


def eigenthings_top(problem, k, tol=1e-6, seed=0, max_iter=None):
    """Top-k largest algebraic eigenvalues by hessian_eigenthings' Lanczos, descending."""
    import hessian_eigenthings as he

    t0 = time.perf_counter()
    op = he.HessianOperator(problem.model, [(problem.x, problem.y)], problem.loss_fn)
    n = op.size
    m = min(n, max_iter or 4 * k + 40)
    runs = []
    while True:
        t = time.perf_counter()
        r = he.lanczos(op, k=k, max_iter=m, tol=tol, reorthogonalize=True, which="LA", seed=seed)
        ok = bool(r.converged.all())
        runs.append({"max_iter": m, "iterations": r.iterations, "converged": ok,
                     "seconds": time.perf_counter() - t})
        if ok or m == n:
            break
        m = min(n, (3 * m + 1) // 2)
    ev = r.eigenvalues.tolist()  # "LA": already descending
    rel = (r.residuals / r.eigenvalues.abs().clamp(min=1e-300)).tolist()
    return {"top": ev, "seconds": time.perf_counter() - t0, "tol": tol, "seed": seed,
            "converged": ok, "max_relative_residual": max(rel), "runs": runs,
            "hvps": sum(x["iterations"] for x in runs)}


@contextlib.contextmanager
def default_dtype(dt):
    old = torch.get_default_dtype()
    torch.set_default_dtype(dt)
    try:
        yield
    finally:
        torch.set_default_dtype(old)


@contextlib.contextmanager
def pyhessian_exact_norm():
    """Opt-in (--pyhessian-exact-norm): swap pyhessian's `normalization` (v / (‖v‖ + 1e-6)) for
    v / ‖v‖ in the two modules that call it, for the duration of the call, to show how much of
    its difference from Lanczos is that 1e-6. The installed files are not touched."""
    import pyhessian.utils as pu
    ph = sys.modules["pyhessian.hessian"]  # the module; `pyhessian.hessian` is the class

    def normalization(v):
        s = float(sum(torch.sum(x * x) for x in v)) ** 0.5
        return [x / s for x in v]

    saved = pu.normalization, ph.normalization
    pu.normalization = ph.normalization = normalization
    try:
        yield
    finally:
        pu.normalization, ph.normalization = saved


@contextlib.contextmanager
def count_hvps():
    """Count pyhessian's Hessian-vector products (its single-batch path calls
    `hessian_vector_product` from pyhessian.hessian's namespace): a counting wrapper around that
    one name for the duration of the call, restored after."""
    ph = sys.modules["pyhessian.hessian"]
    inner, n = ph.hessian_vector_product, [0]

    def counted(*a, **kw):
        n[0] += 1
        return inner(*a, **kw)

    ph.hessian_vector_product = counted
    try:
        yield n
    finally:
        ph.hessian_vector_product = inner


def pyhessian_top(problem, k, max_iter=1000, tol=1e-8, seed=0, exact_norm=False):
    """Top-k eigenvalues by PyHessian's deflated power iteration (by magnitude), sorted
    descending. See the module docstring for the float64 workaround."""
    from pyhessian import hessian

    torch.manual_seed(seed)  # its start vectors come from the global generator
    problem.model.zero_grad(set_to_none=True)
    t0 = time.perf_counter()
    with default_dtype(DT), (pyhessian_exact_norm() if exact_norm else contextlib.nullcontext()), \
            warnings.catch_warnings():
        # its loss.backward(create_graph=True) warns of a .grad reference cycle; we clear .grad after
        warnings.filterwarnings("ignore", message="Using backward\\(\\) with create_graph=True")
        h = hessian(problem.model, problem.criterion, data=(problem.x, problem.y), cuda=False)
        with count_hvps() as hvps:
            ev, _ = h.eigenvalues(maxIter=max_iter, tol=tol, top_n=k)
    sec = time.perf_counter() - t0
    problem.model.zero_grad(set_to_none=True)  # drop the create_graph gradients it leaves
    return {"top": sorted(ev, reverse=True), "seconds": sec, "max_iter": max_iter, "tol": tol,
            "seed": seed, "exact_norm": exact_norm, "found_order": ev, "hvps": hvps[0]}


def relative_differences(a, b):
    return [abs(x - y) / max(abs(x), abs(y), 1e-300) for x, y in zip(a, b)]


def agreement(lanczos_top, power_top):
    """PyHessian's values against eigenthings' by rank, and matched: PyHessian finds eigenvalues
    by magnitude, so some of its k may be negative ones outside the algebraic top k; each of its
    values at or above eigenthings' k-th is matched to the nearest of eigenthings' values."""
    by_rank = relative_differences(lanczos_top, power_top)
    floor = lanczos_top[-1] * (1 - 1e-3) if lanczos_top[-1] > 0 else lanczos_top[-1] * (1 + 1e-3)
    inside = [p for p in power_top if p >= floor]
    matched = [min(relative_differences([p] * len(lanczos_top), lanczos_top)) for p in inside]
    return {"relative_difference": by_rank, "matched_relative_difference": matched,
            "pyhessian_outside_top": len(power_top) - len(inside)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("--top", type=int, required=True)
    ap.add_argument("--reference", default="final")
    ap.add_argument("--snapshot", type=int, default=None, help="row of snapshots.safetensors (default N-1)")
    ap.add_argument("--tools", default="eigenthings,pyhessian")
    ap.add_argument("--out", default=None)
    ap.add_argument("--tol", type=float, default=1e-6, help="eigenthings: Ritz residual / |λ|")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pyhessian-max-iter", type=int, default=1000)
    ap.add_argument("--pyhessian-tol", type=float, default=1e-8)
    ap.add_argument("--pyhessian-exact-norm", action="store_true",
                    help="pyhessian: normalise by ||v||, not ||v|| + 1e-6 (a monkeypatch for the call)")
    ap.add_argument("--dense", action="store_true",
                    help="also the exact spectrum by autograd.functional.hessian + eigvalsh (small P)")
    a = ap.parse_args(argv)
    torch.set_num_threads(2)
    pb = Problem(a.run, a.reference, a.snapshot)
    tools = [t for t in a.tools.split(",") if t]
    res = {"parameters": pb.parameters, "critics": pb.roles, "reference": pb.reference,
           "snapshot": pb.snapshot, "step": pb.step, "episode": pb.episode,
           "batch": int(pb.x.shape[0]), "top_k": a.top, "tools": {}}
    print(f"{a.run}: {pb.parameters} parameters ({'+'.join(pb.roles)}), snapshot {pb.snapshot} "
          f"(step {pb.step}), reference {pb.reference} ({pb.x.shape[0]} samples)")
    for t in tools:
        if t == "eigenthings":
            r = eigenthings_top(pb, a.top, tol=a.tol, seed=a.seed)
            extra = f"{r['hvps']} HVPs, max residual/|λ| {r['max_relative_residual']:.1e}"
        elif t == "pyhessian":
            r = pyhessian_top(pb, a.top, max_iter=a.pyhessian_max_iter, tol=a.pyhessian_tol, seed=a.seed,
                             exact_norm=a.pyhessian_exact_norm)
            extra = f"maxIter {r['max_iter']}, tol {r['tol']:g}" + (", exact norm" if r["exact_norm"] else "")
        else:
            raise SystemExit(f"unknown tool {t!r} (eigenthings, pyhessian)")
        res["tools"][t] = r
        print(f"{t:12s} top-{a.top}: {r['top'][0]:.10g} .. {r['top'][-1]:.10g}  {r['seconds']:.2f} s  ({extra})")
    if a.dense:
        ev = pb.dense_eigenvalues().flip(0)[: a.top].tolist()
        res["dense"] = {"top": ev}
        for t, r in res["tools"].items():
            d = relative_differences(r["top"], ev)
            print(f"{t:12s} vs dense: max relative difference {max(d):.2e}")
    if "eigenthings" in res["tools"] and "pyhessian" in res["tools"]:
        g = agreement(res["tools"]["eigenthings"]["top"], res["tools"]["pyhessian"]["top"])
        res["agreement"] = g
        d, md = g["relative_difference"], g["matched_relative_difference"]
        print(f"eigenthings vs pyhessian: by rank max {max(d):.2e}, median {float(np.median(d)):.2e}; "
              f"{len(md)} matched: max {max(md, default=float('nan')):.2e}, median "
              f"{float(np.median(md)) if md else float('nan'):.2e}; "
              f"{g['pyhessian_outside_top']} of pyhessian's outside the algebraic top {len(d)}")
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=1) + "\n")
    return res


if __name__ == "__main__":
    main()
