#!/usr/bin/env bash
# Every test, Rust and Python, in one command: the README's test command, which CI runs.
# The Python tests run in a virtualenv outside the work tree ($RLSCAPE_VENV, by default
# ~/.cache/rlscape/venv), created on first use and reused after, with the pinned packages of
# python/requirements-test.txt (torch's first install takes minutes); the package itself is
# rebuilt from this checkout every time.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release --workspace
venv="${RLSCAPE_VENV:-$HOME/.cache/rlscape/venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
export PATH="$venv/bin:$PATH"
"$venv/bin/pip" install -q -r python/requirements-test.txt
# maturin comes from the requirements: no isolated build environment to download each time
"$venv/bin/pip" install -q --no-build-isolation --force-reinstall --no-deps ./python
RLSCAPE_BIN="$PWD/target/release/rlscape" "$venv/bin/python" -m pytest python/tests -q
