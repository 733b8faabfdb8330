"""Time the control step against Pinocchio's floor (the same as ``nsppc bench --speed``); see src/nsppc/speed.py."""

from __future__ import annotations

import sys

from nsppc.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "--speed", *sys.argv[1:]]))
