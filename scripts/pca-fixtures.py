"""Oracle values for the PCA directions on the Gram path (N snapshots < P parameters) from
numpy's SVD (tests/fixtures/oracles/pca.safetensors), computed without any of rlscape's code.

Run once, in any virtualenv with numpy and safetensors (not dependencies of rlscape):

    python scripts/pca-fixtures.py tests/fixtures/oracles/pca.safetensors

The snapshots: N = 40 rows of P = 2000 parameters, a point plus coordinates in a planted
plane (a spiral, so both directions carry variance) plus small isotropic noise, rounded to
float32 so the file stores them exactly in half the bytes. Tensors:
- `snapshots` [N, P] f32: the rows;
- `v` [2, P] f64: the first two right singular vectors of the centred rows (np.linalg.svd),
  each signed so the first snapshot's coordinate is ≤ the last's, as rlscape signs them;
- `explained` [2] f64: s_k² / Σ s² of those two;
- `planted` [2, P] f64 and `coords` [N, 2] f64: the planted plane's (orthonormal) basis and each
  snapshot's coordinates in it, before the noise.
"""

import sys

import numpy as np
from safetensors.numpy import save_file

rng = np.random.default_rng(20261217)
n, p = 40, 2000
basis, _ = np.linalg.qr(rng.normal(size=(p, 2)))
t = np.linspace(0, 3 * np.pi, n)
coords = np.stack([3.0 * t * np.cos(t), 1.2 * t * np.sin(t)], axis=1)
centre = rng.normal(0, 1, p)
x = (centre + coords @ basis.T + rng.normal(0, 1e-3, (n, p))).astype(np.float32)
xc = x.astype(np.float64) - x.astype(np.float64).mean(axis=0)
_, s, vt = np.linalg.svd(xc, full_matrices=False)
v = vt[:2].copy()
for k in range(2):
    c = xc @ v[k]
    if c[0] > c[-1]:
        v[k] = -v[k]
save_file({
    "snapshots": x,
    "v": v,
    "explained": (s[:2] ** 2 / (s ** 2).sum()).astype(np.float64),
    "planted": basis.T.copy(),
    "coords": coords,
}, sys.argv[1])
