#!/usr/bin/env bash
# plotly.js for `rlscape report`, from the npm registry, into ~/.cache/rlscape/plotly
# (or $RLSCAPE_PLOTLY_DIR); reused when it is there. The report writes it beside its page.
set -euo pipefail
dir="${RLSCAPE_PLOTLY_DIR:-$HOME/.cache/rlscape/plotly}"
if [ ! -f "$dir/package/plotly.min.js" ]; then
  mkdir -p "$dir"
  (cd "$dir" && npm pack plotly.js-dist-min@4.3.1 --silent >/dev/null && tar xzf plotly.js-dist-min-4.3.1.tgz)
fi
echo "$dir/package/plotly.min.js"
