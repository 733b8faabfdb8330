"""Run the robustness benchmark (the same as ``nsppc bench --robustness``); see benchmarks/ROBUSTNESS.md."""

from __future__ import annotations

import sys

from nsppc.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "--robustness", *sys.argv[1:]]))
