#!/usr/bin/env bash
# Measures the chapter-2 cart-pole variants of docs/decisions.md: each variant is the preset
# configs/ch2-adhdp-cartpole.toml with the overrides shown, over seeds 0-19; "balanced" = the
# final policy's evaluation rollout reaches the 10 000-step cap (summary.json outcome).
# Usage: scripts/ch2-cartpole-variants.sh [OUT_DIR]   (about 5 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/ch2-cartpole-variants}
mkdir -p "$out"
cargo build --release -q
bin=target/release/rlscape
cfg=configs/ch2-adhdp-cartpole.toml
variants=(
  "preset|"
  "thesis literal config|@configs/ch2-adhdp-cartpole-thesis.toml"
  "thesis literal, semi-gradient|@configs/ch2-adhdp-cartpole-thesis.toml adhdp.form=\"semi-gradient\""
  "biases on|adhdp.biases=true"
  "biases on, failure td|adhdp.biases=true adhdp.failure_update=\"td\""
  "failure td|adhdp.failure_update=\"td\""
  "failure none|adhdp.failure_update=\"none\""
  "actor lr 0.3 (Si & Wang)|adhdp.actor_lr=0.3"
  "actor lr 0.3, decay restarting each episode|adhdp.actor_lr=0.3 adhdp.lr_decay.per_episode=true"
  "actor lr 0.05|adhdp.actor_lr=0.05"
  "semi-gradient TD|adhdp.form=\"semi-gradient\""
  "bipolar hidden units|adhdp.hidden_activation=\"bipolar\""
  "actor hidden 6|adhdp.actor_hidden=[6]"
  "thesis lrs 1e-2/1e-3, one pass|adhdp.critic_lr=0.01 adhdp.actor_lr=0.001 adhdp.lr_decay.final_lr=0.001 adhdp.lr_decay.decrement=0.0 adhdp.critic_cycles=1 adhdp.actor_cycles=1 adhdp.critic_threshold=0 adhdp.actor_threshold=0"
)
run_variant() {
  local i=$1 spec=$2
  local name=${spec%%|*} sets=${spec#*|} c=$cfg
  local args=()
  for s in $sets; do
    if [[ $s == @* ]]; then c=${s#@}; else args+=(--set "$s"); fi
  done
  local ok=() n=0
  for seed in $(seq 0 19); do
    d="$out/v$i/seed-$seed"
    rm -rf "$d"
    "$bin" train "$c" --out "$d" --seed "$seed" --no-figures "${args[@]}" >/dev/null 2>&1
    if grep -q '"outcome": "balanced"' "$d/summary.json"; then ok+=("$seed"); fi
  done
  local lo=0
  for s in "${ok[@]}"; do ((s < 10)) && lo=$((lo + 1)); done
  printf '| %s | `%s` | %d/10 | %d/20 | %s |\n' "$name" "${sets:-}" "$lo" "${#ok[@]}" "${ok[*]:-}"
}
echo "| variant | overrides | balanced, seeds 0-9 | seeds 0-19 | balancing seeds |"
echo "|---|---|---|---|---|"
i=0
for spec in "${variants[@]}"; do
  run_variant "$i" "$spec" > "$out/row-$i.md" &
  i=$((i + 1))
  # two at a time: one per core
  if (( i % 2 == 0 )); then wait; fi
done
wait
for j in $(seq 0 $((i - 1))); do cat "$out/row-$j.md"; done
