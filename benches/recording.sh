#!/usr/bin/env bash
# Bytes written and peak memory of recording N snapshots (issue 17): `rlscape train` with
# one-step episodes, so every episode end is a snapshot and a checkpoint, N = 10⁴ and 10⁵ on
# the chapter-2 cart-pole (496-byte rows) and 10⁴ on chapter 4's 64×64 networks (78 KB rows).
# Bytes are the process's write(2) total (/proc's wchar, which a waiting shell inherits from
# its reaped child); memory is GNU time's maximum resident set.
#
#   benches/recording.sh [BIN ...]     (default target/release/rlscape; give an older build
#                                       beside it to compare, e.g. one built at 4bb75e7)
set -euo pipefail
cd "$(dirname "$0")/.."
bins=("$@")
[ ${#bins[@]} -eq 0 ] && bins=(target/release/rlscape)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for spec in "ch2-adhdp-cartpole 10000" "ch2-adhdp-cartpole 100000" "ch4-adhdp-basic 10000"; do
  set -- $spec
  for bin in "${bins[@]}"; do
    line=$(bash -c '
      /usr/bin/time -f "peak %M kB, %e s" "$0" train "$1" --out "$2/run" --no-figures \
        --set adhdp.episodes="$3" --set plant.max_steps=1 >/dev/null 2>"$2/err"
      echo "$(tail -1 "$2/err"), $(awk "/^wchar/ {printf \"%.1f MB written\", \$2 / 1e6}" /proc/$$/io)"
    ' "$bin" "configs/$1.toml" "$tmp" "$2")
    snaps=$(stat -c %s "$tmp/run/snapshots.safetensors")
    echo "$1, $2 snapshots ($(awk "BEGIN {printf \"%.1f\", $snaps / 1e6}") MB of them), $bin: $line"
    rm -rf "$tmp/run"
  done
done
