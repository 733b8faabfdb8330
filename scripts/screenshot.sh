#!/usr/bin/env bash
# Render a replay (an HTML file written by nsppc.export_html) to a PNG with headless Chromium, for the README.
#
#   scripts/screenshot.sh OUT.png REPLAY.html [WIDTHxHEIGHT]     (default size 1200x900)
#
# The capture is taken once the page has loaded (the replay draws its whole scene while loading), with the
# flags of nsppc.viz.replay.CHROMIUM_FLAGS; the browser is killed after 60 s. Needs Chromium: scripts/install_chromium.sh.
# Uses the project's virtual environment (.venv) unless PYTHON names another interpreter with nsppc installed.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="${PYTHON:-$root/.venv/bin/python}"
if [ $# -lt 2 ] || [ $# -gt 3 ]; then
  echo "usage: $0 OUT.png REPLAY.html [WIDTHxHEIGHT]" >&2
  exit 2
fi
exec "$python" - "$@" <<'PY'
import re
import sys

from nsppc.viz.replay import ReplayError, screenshot

out, page = sys.argv[1], sys.argv[2]
size = sys.argv[3] if len(sys.argv) > 3 else "1200x900"
match = re.fullmatch(r"(\d+)x(\d+)", size)
if match is None:
    sys.exit(f"error: size must be WIDTHxHEIGHT, for example 1200x900, got {size!r}")
try:
    written = screenshot(page, out, size=(int(match.group(1)), int(match.group(2))))
except (ReplayError, OSError) as error:
    sys.exit(f"error: {error}")
print(written)
PY
