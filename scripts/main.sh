#!/usr/bin/env bash
# The main job: set up, then run the paper's planar scenario and write its outputs to out/paper.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
cd "$root"
exec "$root/.venv/bin/nsppc" run "${1:-configs/paper_planar_step.yaml}" --out "${2:-out/paper}"
