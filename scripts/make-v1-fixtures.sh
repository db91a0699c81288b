#!/usr/bin/env bash
# Regenerates tests/fixtures/runs-v1: three short runs in the run format rlscape-run/1, with the
# landscapes and views the /1 code computed from them. They were written by commit 6405168, the
# last one that wrote /1; tests check that today's reader analyses these runs to the same
# numbers. Usage: scripts/make-v1-fixtures.sh [OUT] (default: tests/fixtures/runs-v1).
set -euo pipefail
top=$(git rev-parse --show-toplevel)
out=$(realpath -m "${1:-$top/tests/fixtures/runs-v1}")
work=$(mktemp -d)
trap 'git -C "$top" worktree remove --force "$work/src" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git -C "$top" worktree add --detach "$work/src" 6405168 >/dev/null
cargo build --release --manifest-path "$work/src/Cargo.toml" -p rlscape
B="$work/src/target/release/rlscape"
C="$work/src/configs"
rm -rf "$out" && mkdir -p "$out" && cd "$out"
"$B" train "$C/ch4-adhdp-stabilizers-tps.toml" --out adhdp-ch4 --set adhdp.episodes=6 \
  --set plant.max_steps=150 --set 'adhdp.critic_hidden=[8,8]' --set 'adhdp.actor_hidden=[8,8]' \
  --set adhdp.actor_freeze_steps=100 --set 'record.reference_episodes=[3]' \
  --set record.trace_every=50 --set record.state_every=10 --no-figures
"$B" train "$C/ch3-sac-spacecraft.toml" --out sac-ch3 --set sac.total_steps=600 --set sac.hidden=8 \
  --set sac.batch_size=32 --set sac.snapshot_every=100 --set 'sac.reference_steps=[300]' \
  --set record.state_every=20 --no-figures
"$B" train "$C/ch2-adhdp-cartpole.toml" --out adhdp-ch2 --seed 2 --set adhdp.episodes=8 \
  --set 'record.reference_episodes=[5]' --no-figures
for r in adhdp-ch4 sac-ch3 adhdp-ch2; do
  for net in critic actor; do "$B" landscape $r --out expected/$r-$net --grid 11 --net $net; done
  "$B" landscape $r --out expected/$r-critic-filter --grid 11 --directions filter
  "$B" views $r --out expected/$r-views --window 50
done
"$B" landscape adhdp-ch4 --out expected/adhdp-ch4-critic-episode-3 --grid 11 --reference episode-3
"$B" landscape sac-ch3 --out expected/sac-ch3-critic-step-300 --grid 11 --reference step-300
find expected \( -name '*.png' -o -name '*.svg' \) -delete
