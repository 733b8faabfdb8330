#!/usr/bin/env bash
# Create the project's virtual environment and install exactly the locked set of packages into it.
#
#   scripts/setup.sh [main|test]     (default: test)
#
#   main   requirements/main.txt: what nsppc needs to run (scripts/main.sh)
#   test   requirements/test.txt: the same versions plus the test tools, ruff and mypy (scripts/test.sh, .ci/run)
#
# The locks pin every package, direct and transitive, with its hashes (pip's hash-checking mode); nsppc itself is
# installed editable, without build isolation, with the locked setuptools. Packages in the environment that the
# lock does not name are removed, so the environment holds the lock and nothing else. A second call with the same
# lock, pyproject.toml and interpreter does nothing. The locks are rewritten only by scripts/upgrade.sh.
#
# Environment: PYTHON, the interpreter (default python3); NSPPC_VENV, the environment's folder (default .venv);
# NSPPC_LOCKS, the folder of the locks (default requirements; scripts/upgrade.sh sets it to check new locks).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="${PYTHON:-python3}"
venv="${NSPPC_VENV:-$root/.venv}"
set_name="${1:-test}"
case "$set_name" in
  main | test) ;;
  *) echo "error: unknown set '$set_name'; choose main or test" >&2; exit 2 ;;
esac
locks="${NSPPC_LOCKS:-$root/requirements}"
lock="$locks/$set_name.txt"

# The interpreter, against pyproject.toml's requires-python, before anything is created. Written for any Python 3,
# since the interpreter being checked may be older than the one nsppc supports.
if ! command -v "$python" >/dev/null 2>&1; then
  echo "error: no Python interpreter '$python'; install Python 3.11 or set PYTHON=/path/to/python3.11" >&2
  exit 1
fi
"$python" - "$root/pyproject.toml" <<'PY'
import re
import sys

text = open(sys.argv[1]).read()
spec = re.search(r'^requires-python\s*=\s*"([^"]+)"', text, re.M).group(1)
have = sys.version_info[:3]
compare = {">=": lambda a, b: a >= b, ">": lambda a, b: a > b, "<=": lambda a, b: a <= b, "<": lambda a, b: a < b,
           "==": lambda a, b: a == b, "!=": lambda a, b: a != b}
for clause in spec.split(","):
    op, version = re.fullmatch(r"\s*(>=|<=|==|!=|>|<)\s*([0-9.]+)\s*", clause).groups()
    bound = tuple(int(part) for part in version.split("."))
    if not compare[op](have[: len(bound)], bound):
        sys.exit("error: nsppc needs Python %s (pyproject.toml's requires-python), %s is %s; install Python 3.11 "
                 "and run again with PYTHON=/path/to/python3.11" % (spec, sys.executable, ".".join(map(str, have))))
PY

# What the environment must hold: the lock, pyproject.toml (the editable install's metadata) and the interpreter.
digest_of() {
  cat "$1" "$root/pyproject.toml" | "$python" -c \
    'import hashlib, sys; print(hashlib.sha256(sys.stdin.buffer.read() + sys.version.encode()).hexdigest())'
}
stamp="$venv/.nsppc-lock"
if [ -f "$stamp" ]; then
  installed="$(cat "$stamp")"
  # The test set holds the main set's versions, so an environment set up for the tests also serves the main job.
  if [ "$installed" = "test $(digest_of "$locks/test.txt")" ] \
    || { [ "$set_name" = main ] && [ "$installed" = "main $(digest_of "$lock")" ]; }; then
    echo "environment up to date: $venv (${installed%% *} lock)"
    exit 0
  fi
fi

if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
fi
rm -f "$stamp"
pip=("$venv/bin/python" -m pip --disable-pip-version-check --no-input --quiet)
echo "installing $lock into $venv"
"${pip[@]}" install --require-hashes --no-deps --only-binary :all: -r "$lock"
# (setuptools' note on editable installs, printed as a warning on every install, is silenced)
PYTHONWARNINGS=ignore "${pip[@]}" install --no-deps --no-build-isolation --editable "$root"
"$venv/bin/python" "$root/scripts/locks.py" prune "$lock"
"${pip[@]}" check
echo "$set_name $(digest_of "$lock")" > "$stamp"
echo "environment ready: $venv ($set_name lock)"
