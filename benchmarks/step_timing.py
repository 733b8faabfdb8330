"""Time the control step against Pinocchio (the same as ``nsppc bench --speed``); see src/nsppc/bench/speed.py.

Also the point-force scenarios with and without the force (src/nsppc/bench/force_timing.py) and the paper
scenario's real-time factor.
"""

from __future__ import annotations

import sys

from nsppc.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "--speed", *sys.argv[1:]]))
