#!/usr/bin/env bash
# The return surface's benchmark (issue 14): a 31×31 surface, K = 8 episodes of 500 steps a
# point, of a chapter-4 actor (7-64-64-3). The chapter's policies fail within a few hundred
# steps, which would time less than the full workload, so the run is copied with the plant's
# failure limits removed (run.json: attitude_limit and rate_limit null): every episode then runs
# its 500 steps, 3.84·10⁶ plant steps in all. Beside it, the reward-surfaces way on the same
# machine: benches/peers/sb3_surface.py (SB3's evaluate_policy per point).
#
#   benches/surface.sh RUN      (e.g. DIR/runs/ch4-adhdp-stabilizers.seed0/run of
#                                `rlscape reproduce chapter4 --seeds 1 --out DIR`)
set -euo pipefail
cd "$(dirname "$0")/.."
run=${1:?give a chapter-4 run directory}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp -r "$run" "$tmp/run"
python3 - "$tmp/run/run.json" <<'PY'
import json, sys
p = sys.argv[1]
m = json.load(open(p))
m["plant"]["attitude_limit"] = None
m["plant"]["rate_limit"] = None
json.dump(m, open(p, "w"))
PY
for i in 1 2 3; do
  /usr/bin/time -f "  %e s wall, %M kB peak" target/release/rlscape surface "$tmp/run" --out "$tmp/s$i" --horizon 500 2>&1 | tail -2
done
# issue 13's robustness benchmark on the same copy: 256 plants at each of the 5 default sizes,
# initial attitudes turned up to 30°, 1280 full 5000-step flights
/usr/bin/time -f "  %e s wall, %M kB peak" target/release/rlscape robustness "$tmp/run" --out "$tmp/rob" --attitude 30 2>&1 | tail -2
