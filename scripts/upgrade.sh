#!/usr/bin/env bash
# Move the locks to the newest versions that pyproject.toml allows, keeping them only if everything passes.
#
#   scripts/upgrade.sh
#
# 1. Re-resolves requirements/test.txt, main.txt (the same versions, without the test tools) and upgrade.txt (this
#    script's resolver, pip-tools) to the newest releases, with pip-compile, into .upgrade/requirements.
# 2. Installs the new test set into a new environment (.upgrade/venv) and runs the whole check there:
#    scripts/test.sh (ruff, mypy, the test suite, which also checks the locks against pyproject.toml).
# 3. Only if all of it passes, replaces the locks in requirements/ and prints what changed (package old -> new).
#    Otherwise the locks stay as they were; .upgrade/ keeps the candidate locks and the environment to look into.
#
# Needs the package index, and takes about as long as a fresh set-up, resolution and test suite (15-25 min).
# Run it when a dependency has a release you want, or monthly; commit the three locks it rewrites.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="${PYTHON:-python3}"
work="$root/.upgrade"
cd "$root"
rm -rf "$work"
mkdir -p "$work/requirements"
trap 'echo "upgrade failed: the locks in requirements/ are unchanged; the candidate is in .upgrade/" >&2' ERR

echo "resolver: requirements/upgrade.txt into .upgrade/resolver"
"$python" -m venv "$work/resolver"
"$work/resolver/bin/python" -m pip --disable-pip-version-check --quiet install --require-hashes --no-deps \
  -r requirements/upgrade.txt
# The current locks seed the candidates, so that the hashes of versions that did not change are not fetched again.
cp requirements/main.txt requirements/test.txt requirements/upgrade.txt "$work/requirements/"
compile() {
  CUSTOM_COMPILE_COMMAND="scripts/upgrade.sh" "$work/resolver/bin/pip-compile" --quiet --upgrade --allow-unsafe \
    --generate-hashes --no-emit-index-url --no-emit-find-links --strip-extras "$@"
}
echo "resolving the newest versions (pip-compile)"
compile --extra test -o .upgrade/requirements/test.txt pyproject.toml requirements/installer.in
# main.txt is constrained to test.txt's versions, so that the main job and the tests run the same packages.
compile -c .upgrade/requirements/test.txt -o .upgrade/requirements/main.txt pyproject.toml requirements/installer.in
sed -i 's#-c \.upgrade/requirements/test\.txt#-c requirements/test.txt#' "$work/requirements/main.txt"
compile -o .upgrade/requirements/upgrade.txt requirements/upgrade.in

echo "checking the new test set in .upgrade/venv (scripts/test.sh)"
NSPPC_VENV="$work/venv" NSPPC_LOCKS="$work/requirements" bash scripts/test.sh

trap - ERR
for name in test main upgrade; do
  echo "requirements/$name.txt:"
  "$python" scripts/locks.py changes "requirements/$name.txt" "$work/requirements/$name.txt" | sed 's/^/  /'
  mv "$work/requirements/$name.txt" "requirements/$name.txt"
done
rm -rf "$work"
echo "locks rewritten; scripts/setup.sh installs them into .venv on its next run"
