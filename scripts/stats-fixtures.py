"""Oracle values for crates/stats from numpy and scipy (tests/fixtures/stats/cases.json).

Run once, in any virtualenv with numpy and scipy (not a dependency of rlscape):

    python scripts/stats-fixtures.py tests/fixtures/stats/cases.json

Each case holds two samples (x, y) with ties, a third paired with x, and:
- scipy.stats.spearmanr(x, z).statistic;
- scipy.stats.mannwhitneyu(x, y, alternative="two-sided", method="asymptotic") (U of x, p),
  with the continuity correction (scipy's default);
- the AUC P(X > Y) + P(X = Y)/2, counted pair by pair;
- the bootstrap percentile interval of the median of x at 95 %: the resamples drawn here with
  numpy's default_rng(seed) (their indices are in the fixture, so rlscape's interval code is
  checked on the same resamples) and np.percentile (linear) of the resampled medians.
"""

import json
import sys

import numpy as np
from scipy import stats

rng = np.random.default_rng(20261216)
cases = []
for k, (nx, ny) in enumerate([(5, 7), (12, 9), (40, 88), (3, 3), (64, 64)]):
    # rounded so that ties occur, within and across the samples
    x = np.round(rng.normal(0.3 * k, 1.0, nx), 1)
    y = np.round(rng.normal(0.0, 1.2, ny), 1)
    z = np.round(x * 0.7 + rng.normal(0, 1.0, nx), 1)
    u, p = stats.mannwhitneyu(x, y, alternative="two-sided", method="asymptotic")
    auc = (np.sum(x[:, None] > y[None, :]) + 0.5 * np.sum(x[:, None] == y[None, :])) / (nx * ny)
    b_rng = np.random.default_rng(k)
    reps = 200
    idx = b_rng.integers(0, nx, size=(reps, nx))
    # one resample at a time: np.median along an axis averages the middle pair another way
    # (0.45 where the 1-D median of the same values is 0.44999999999999996)
    meds = np.array([np.median(x[r]) for r in idx])
    lo, hi = np.percentile(meds, [2.5, 97.5])
    cases.append(
        {
            "x": x.tolist(),
            "y": y.tolist(),
            "z": z.tolist(),
            "spearman_xz": float(stats.spearmanr(x, z).statistic),
            "ranks_x": stats.rankdata(x).tolist(),
            "mwu_u": float(u),
            "mwu_p": float(p),
            "auc": float(auc),
            "median_x": float(np.median(x)),
            "bootstrap_indices": idx.tolist(),
            "bootstrap_medians": meds.tolist(),
            "bootstrap_ci": [float(lo), float(hi)],
        }
    )
out = sys.argv[1] if len(sys.argv) > 1 else "tests/fixtures/stats/cases.json"
with open(out, "w") as f:
    json.dump({"numpy": np.__version__, "scipy": __import__("scipy").__version__, "cases": cases}, f)
print(out, len(cases), "cases")
