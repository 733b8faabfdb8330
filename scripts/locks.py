"""The project's lock files (``requirements/*.txt``, written by pip-compile): read them, prune, compare.

Standard library only, since it runs before anything else is trusted::

    python scripts/locks.py prune LOCK        uninstall from this interpreter's environment every distribution
                                              that LOCK does not pin (nsppc itself excepted); scripts/setup.sh
    python scripts/locks.py changes OLD NEW   print each package whose pin differs, ``name old -> new``;
                                              scripts/upgrade.sh
"""

from __future__ import annotations

import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)")


def canonical(name: str) -> str:
    """A distribution's name as PEP 503 compares names (case, ``-``, ``_`` and ``.`` folded)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def pins(lock: Path) -> dict[str, str]:
    """The canonical name and exact version of every distribution that a lock file pins."""
    found = {}
    for line in lock.read_text().splitlines():
        match = _PIN.match(line)
        if match:
            found[canonical(match.group(1))] = match.group(2)
    return found


def prune(lock: Path) -> None:
    """Uninstall from this environment what ``lock`` does not pin."""
    keep = set(pins(lock)) | {"nsppc"}
    extra = sorted({canonical(dist.metadata["Name"]) for dist in metadata.distributions()} - keep)
    if extra:
        print(f"removing what {lock.name} does not name: {', '.join(extra)}")
        subprocess.run([sys.executable, "-m", "pip", "uninstall", "--yes", "--quiet", *extra], check=True)


def changes(old: dict[str, str], new: dict[str, str]) -> list[str]:
    """One line per package whose pin differs between two locks: ``name old -> new`` (``-`` for none)."""
    return [
        f"{name} {old.get(name, '-')} -> {new.get(name, '-')}"
        for name in sorted(old.keys() | new.keys())
        if old.get(name) != new.get(name)
    ]


def main(argv: list[str]) -> int:
    """Run the command named by ``argv`` (see the module's docstring)."""
    if len(argv) == 2 and argv[0] == "prune":
        prune(Path(argv[1]))
        return 0
    if len(argv) == 3 and argv[0] == "changes":
        lines = changes(pins(Path(argv[1])), pins(Path(argv[2])))
        print("\n".join(lines) if lines else "no version changed")
        return 0
    print("usage: locks.py prune LOCK | locks.py changes OLD NEW", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
