#!/usr/bin/env bash
# Retrain the two policies shipped in hmamp/data/runs/ and record how they were made.
#   [MOTIONS=path/to/hammer_motions] [METHODS="hmamp rl-noamp"] scripts/train_shipped.sh [ITERATIONS [hmamp train options...]]
# Both use the cpu preset on MOTIONS (default: the built-in clip); RL-noAMP is trained with
# --method rl-noamp (no style reward, no clone of the clips). METHODS picks which (e.g. one per
# call, two calls side by side).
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
  cmd=(.venv/bin/hmamp train --preset cpu --out "$run" --no-progress "${extra[@]}")
  start=$(date -u +%FT%TZ)
  "${cmd[@]}"
  dest=hmamp/data/runs/$method
  mkdir -p "$dest"
  cp "$run/policy.pt" "$run/config.yaml" "$run/metrics.csv" "$dest/"
  cat > "$dest/PROVENANCE.md" <<EOM
# $method policy shipped with HMAMP

Trained by this project on $(nproc) CPU cores, started $start, commit \`$commit\`:

    ${cmd[*]}

Files: \`policy.pt\` (exported deterministic actor, weights only), \`config.yaml\` (the full run
config), \`metrics.csv\` (training scalars per iteration, for the report's curves).
EOM
done
