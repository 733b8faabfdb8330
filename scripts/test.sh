#!/usr/bin/env bash
# Set up (the locked test set: scripts/setup.sh test), then run the linter (ruff), the type checker (mypy) and the
# whole test suite (pytest; arguments are passed to it). NSPPC_VENV and NSPPC_LOCKS as for scripts/setup.sh.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${NSPPC_VENV:-$root/.venv}"
bash "$root/scripts/setup.sh" test
command -v chromium >/dev/null 2>&1 || bash "$root/scripts/install_chromium.sh"  # the replay tests render HTML
cd "$root"
"$venv/bin/ruff" check src tests benchmarks scripts
"$venv/bin/mypy"
exec "$venv/bin/python" -m pytest "$@"
