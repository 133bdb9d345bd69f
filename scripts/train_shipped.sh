#!/usr/bin/env bash
# Retrain the two policies shipped in hmamp/data/runs/ and record how they were made.
#   [MOTIONS=path/to/hammer_motions] [METHODS="hmamp rl-noamp"] scripts/train_shipped.sh [ITERATIONS [hmamp train options...]]
# Both use the prior preset on MOTIONS (default: the built-in clip); RL-noAMP is trained with
# --method rl-noamp (no style reward, no clone of the clips). METHODS picks which (e.g. one per
# call, two calls side by side). The policy shipped is the run's kept look (policy_best.pt) where
# it has looks, else its last policy.
set -euo pipefail
cd "$(dirname "$0")/.."
iters=${1:-}
shift || true
commit=$(git rev-parse HEAD)
for method in ${METHODS:-hmamp rl-noamp}; do
  extra=()
  [ "$method" = rl-noamp ] && extra+=(--method rl-noamp)
  [ -n "$iters" ] && extra+=(--iterations "$iters")
  [ -n "${MOTIONS:-}" ] && extra+=(--motions "$MOTIONS")
  extra+=("$@")
  run=runs/shipped_$method
  rm -rf "$run"
  cmd=(.venv/bin/hmamp train --preset prior --out "$run" --no-progress "${extra[@]}")
  start=$(date -u +%FT%TZ)
  "${cmd[@]}"
  dest=hmamp/data/runs/$method
  mkdir -p "$dest"
  policy=$run/policy.pt
  [ -f "$run/policy_best.pt" ] && policy=$run/policy_best.pt
  cp "$policy" "$dest/policy.pt"
  cp "$run/config.yaml" "$run/metrics.csv" "$dest/"
  [ -f "$run/looks.json" ] && cp "$run/looks.json" "$dest/"
  cat > "$dest/PROVENANCE.md" <<EOM
# $method policy shipped with HMAMP

Trained by this project on $(nproc) CPU cores, started $start, commit \`$commit\`:

    ${cmd[*]}

Files: \`policy.pt\` (exported deterministic actor, weights only: $(basename "$policy") of the run),
\`config.yaml\` (the full run config), \`metrics.csv\` (training scalars per iteration, for the
report's curves), \`looks.json\` where the run had looks (which one was kept, and why).
EOM
done
