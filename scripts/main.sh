#!/usr/bin/env bash
# The main job: set up (the locked main set: scripts/setup.sh main), then run the paper's planar scenario and
# write its outputs to out/paper.   scripts/main.sh [CONFIG [OUT]]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${NSPPC_VENV:-$root/.venv}"
bash "$root/scripts/setup.sh" main
cd "$root"
exec "$venv/bin/nsppc" run "${1:-configs/paper_planar_step.yaml}" --out "${2:-out/paper}"
