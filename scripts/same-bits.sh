#!/usr/bin/env bash
# Same bits: every *.safetensors, *.csv and per-step log that `reproduce chapter2`,
# `reproduce chapter4`, `reproduce chapter3 --quick --seeds 1` and a 3000-step `train configs/ch3-sac-spacecraft.toml` write must be
# byte-identical between an earlier commit and this work tree (issue 31's acceptance).
#
#   scripts/same-bits.sh BASE_COMMIT [WORK_DIR]
#
# BASE_COMMIT is built once in a git worktree with its own target directory, cached under
# ~/.cache/rlscape/same-bits/<commit> (or $RLSCAPE_SAME_BITS_CACHE), and its outputs are kept
# there too, so a second check against the same commit only builds and runs this tree.
# Prints one line per differing file, the tables' differences, and a summary; exits 1 when any
# safetensors/csv/zst file differs.
set -euo pipefail

base=${1:?usage: scripts/same-bits.sh BASE_COMMIT [WORK_DIR]}
repo=$(cd "$(dirname "$0")/.." && pwd)
base=$(git -C "$repo" rev-parse --verify "$base^{commit}")
cache=${RLSCAPE_SAME_BITS_CACHE:-$HOME/.cache/rlscape/same-bits}/$base
work=${2:-$(mktemp -d)}
mkdir -p "$cache" "$work"

# the three jobs of the acceptance, written under $2 by the binary $1
jobs() {
  local bin=$1 out=$2
  mkdir -p "$out"
  "$bin" reproduce chapter2 --out "$out/chapter2" >"$out/chapter2.log" 2>&1
  "$bin" reproduce chapter4 --out "$out/chapter4" >"$out/chapter4.log" 2>&1
  # Table 3.1's shape and figures from one seed of the quick plan (the full chapter is an hour)
  "$bin" reproduce chapter3 --quick --seeds 1 --out "$out/chapter3" >"$out/chapter3.log" 2>&1
  "$bin" train "$repo/configs/ch3-sac-spacecraft.toml" --out "$out/sac" \
    --set sac.total_steps=3000 --set sac.snapshot_every=500 \
    --set 'sac.reference_steps=[1000, 3000]' >"$out/sac.log" 2>&1
}

if [[ ! -f $cache/done ]]; then
  echo "building $base (once; cached in $cache)"
  rm -rf "$cache/src" "$cache/out"
  git -C "$repo" worktree add --detach "$cache/src" "$base" >/dev/null
  CARGO_TARGET_DIR=$cache/target cargo build --release --quiet \
    --manifest-path "$cache/src/Cargo.toml" -p rlscape
  git -C "$repo" worktree remove --force "$cache/src"
  echo "running $base's jobs"
  jobs "$cache/target/release/rlscape" "$cache/out"
  touch "$cache/done"
fi

echo "building this tree"
cargo build --release --quiet --manifest-path "$repo/Cargo.toml" -p rlscape
echo "running this tree's jobs in $work"
rm -rf "$work/out"
jobs "$repo/target/release/rlscape" "$work/out"

differ=0 same=0
cd "$cache/out"
while IFS= read -r -d '' f; do
  if [[ ! -f $work/out/$f ]]; then
    echo "missing: $f"; differ=$((differ + 1))
  elif cmp -s "$f" "$work/out/$f"; then
    same=$((same + 1))
  else
    echo "differs: $f"; differ=$((differ + 1))
  fi
done < <(find . \( -name '*.safetensors' -o -name '*.csv' -o -name 'steps.zst' \) -print0 | sort -z)

# (chapter3.md holds training speeds and the output's path, so it is not compared)
for t in chapter2/table_2_1.md chapter2/seeds.md chapter4/variants.md chapter4/claims.md \
  chapter3/table_3_1.md; do
  if ! diff -q "$t" "$work/out/$t" >/dev/null 2>&1; then
    echo "table changed: $t"
    diff "$t" "$work/out/$t" || true
  else
    echo "table unchanged: $t"
  fi
done

echo "same bits: $same files identical, $differ differ or missing (base $base, outputs in $work/out)"
[[ $differ -eq 0 ]]
