#!/usr/bin/env bash
# Set up, then run the whole test suite (pytest), the linter (ruff) and the type checker (mypy).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
command -v chromium >/dev/null 2>&1 || bash "$root/scripts/install_chromium.sh"  # the replay tests render HTML
cd "$root"
"$root/.venv/bin/ruff" check src tests benchmarks
"$root/.venv/bin/mypy"
exec "$root/.venv/bin/python" -m pytest "$@"
