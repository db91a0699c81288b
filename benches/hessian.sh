#!/usr/bin/env bash
# The Hessian benchmark (issue 13, part 1): the top 50 eigenvalues of the SB3-sized SAC critic's
# match loss (10-256-256-1 ReLU, 68 865 parameters, the final reference batch's 64 samples) by
# `rlscape hessian`, three runs, then the same eigenvalues by hessian-eigenthings' Lanczos and by
# PyHessian's deflated power iteration (benches/peers/torch_hessian.py, float64, 2 threads) in
# the same window, with each tool's agreement with rlscape.
#
#   benches/hessian.sh [--no-pyhessian]      (PyHessian's top 50 takes about 6 minutes)
#
# Needs the test virtualenv (scripts/test.sh makes it: ~/.cache/rlscape/venv).
set -euo pipefail
cd "$(dirname "$0")/.."
py=${RLSCAPE_VENV:-$HOME/.cache/rlscape/venv}/bin/python
tools=eigenthings,pyhessian
[ "${1:-}" = "--no-pyhessian" ] && tools=eigenthings
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cargo build --release -q
target/release/rlscape train configs/ch3-sac-spacecraft.toml --out "$tmp/run" \
  --set sac.total_steps=3000 --set sac.snapshot_every=1000 --set sac.reference_steps=[] --no-figures >/dev/null
for i in 1 2 3; do
  /usr/bin/time -f "  %e s wall, %M kB peak" target/release/rlscape hessian "$tmp/run" --out "$tmp/h$i" --top 50 2>&1 | tail -2
done
"$py" benches/peers/torch_hessian.py "$tmp/run" --top 50 --tools "$tools" --out "$tmp/peer.json"
"$py" - "$tmp/h1/hessian.json" "$tmp/peer.json" <<'PY'
import json, sys
ours = json.load(open(sys.argv[1]))["top"]
peer = json.load(open(sys.argv[2]))["tools"]
for name, t in peer.items():
    rel = [abs(a - b) / abs(b) for a, b in zip(ours, t["top"])]
    agree = sum(r <= 1e-4 for r in rel)
    print(f"{name}: {t['seconds']:.1f} s; {agree} of 50 within 1e-4 of rlscape's (largest difference {max(rel):.1e})")
PY
