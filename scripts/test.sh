#!/usr/bin/env bash
# Every test, Rust and Python, in one command: the README's test command, which CI runs.
# The Python tests run in a virtualenv outside the work tree ($RLSCAPE_VENV, by default
# ~/.cache/rlscape/venv), created on first use and reused after, with the pinned packages of
# python/requirements-test.txt (torch's first install takes minutes); the package itself is
# built from this checkout every time, as the wheel a user installs, and installed from it. It
# ends by saying what was skipped and why (a test that cannot reach Slurm, Chromium or a CPU's
# kernels passes early, and cargo hides its note), then one line counting every test.
#
# `scripts/test.sh --fast`, which is `cargo test --release --workspace`, is the fast tier (a few
# minutes, no Python, no Slurm, no browser): every crate's unit and oracle tests (PyTorch, scipy
# and SB3 fixtures, finite differences, physics) and the generated reference's check. The
# binary's end-to-end tests (crates/cli/tests: trainings through the command line, Slurm,
# Chromium) need the `e2e` feature, which the full tier turns on, then pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = "--fast" ]; then
  exec cargo test --release --workspace
elif [ -n "${1:-}" ]; then
  echo "error: scripts/test.sh: unknown argument \`$1\`; give none (every test) or --fast (the fast tier)" >&2
  exit 2
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
export RLSCAPE_SKIP_LOG="$work/skipped"
: > "$RLSCAPE_SKIP_LOG"
cargo test --release --workspace --features rlscape/e2e 2>&1 | tee "$work/cargo.log"
venv="${RLSCAPE_VENV:-$HOME/.cache/rlscape/venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
export PATH="$venv/bin:$PATH"
"$venv/bin/pip" install -q -r python/requirements-test.txt
# the wheel a pip user gets, built once: abi3 (every CPython from 3.9), manylinux2014 (glibc
# 2.17) through zig, kernels chosen at run time. It is what the test virtualenv runs, and
# python/tests/test_wheel.py installs the same file into a fresh virtualenv without cargo.
# maturin and zig come from the requirements: no isolated build environment to download
(cd python && "$venv/bin/maturin" build -q --release --zig --compatibility manylinux2014 -o "$work/wheel")
wheel="$(ls "$work"/wheel/rlscape-*.whl)"
"$venv/bin/pip" install -q --force-reinstall --no-deps "$wheel"
export RLSCAPE_WHEEL="$wheel"
RLSCAPE_BIN="$PWD/target/release/rlscape" "$venv/bin/python" -m pytest python/tests -q -rs 2>&1 \
  | tee "$work/pytest.log"
# the closing summary: what was skipped and why, then the counts (a Rust test that returned
# early for want of Slurm (its line starts "test ") is counted as skipped, not passed)
early="$(sort -u "$RLSCAPE_SKIP_LOG" | grep -c '^test ' || true)"
sed -n 's/^SKIPPED //p' "$work/pytest.log" >> "$RLSCAPE_SKIP_LOG"
read -r rp rf ri < <(awk '/^test result:/ {
    for (i = 1; i <= NF; i++) {
      if ($(i+1) ~ /^passed/) p += $i; if ($(i+1) ~ /^failed/) f += $i; if ($(i+1) ~ /^ignored/) g += $i
    } } END { print p + 0, f + 0, g + 0 }' "$work/cargo.log")
last="$(grep -E '[0-9]+ passed' "$work/pytest.log" | tail -n 1 || true)"
pp="$(sed -n 's/.*\b\([0-9]\+\) passed.*/\1/p' <<<"$last")"
pf="$(sed -n 's/.*\b\([0-9]\+\) failed.*/\1/p' <<<"$last")"
ps="$(sed -n 's/.*\b\([0-9]\+\) skipped.*/\1/p' <<<"$last")"
echo
if [ -s "$RLSCAPE_SKIP_LOG" ]; then
  echo "skipped: $(sort -u "$RLSCAPE_SKIP_LOG" | awk 'BEGIN { ORS = "" } NR > 1 { print " | " } { print }')"
else
  echo "skipped: nothing (Slurm, Chromium and this CPU's kernels were all there)"
fi
echo "all: $((rp - early + ${pp:-0})) passed, $((rf + ${pf:-0})) failed, $((ri + early + ${ps:-0})) skipped"
