"""Run the PPC-vs-baselines benchmark (the same as ``nsppc bench``); see benchmarks/README.md."""

from __future__ import annotations

import sys

from nsppc.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
