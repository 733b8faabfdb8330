"""The control step's records (nsppc.control.law_data, law_work, records): every field made, one layout."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from nsppc.control.law_data import diagnostics_layout
from nsppc.control.law_work import WORK_FIELDS


def test_new_work_makes_every_work_array_with_its_number_of_dimensions() -> None:
    """Run uncompiled, where a record is a plain object: the constructor's fields are exactly WORK_FIELDS."""
    script = (
        "import json; from nsppc.control.law_work import new_work; "
        "work = new_work(7, 3); print(json.dumps({k: v.ndim for k, v in vars(work).items()}))"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], env={**os.environ, "NUMBA_DISABLE_JIT": "1"},
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    made = json.loads(result.stdout.strip().splitlines()[-1])
    assert made == WORK_FIELDS


def test_the_diagnostics_layout_is_contiguous_and_sized_by_the_task() -> None:
    n, m = 7, 3
    layout = diagnostics_layout(n, m)
    start = 0
    for name, (first, size) in layout.items():
        assert first == start, name
        start += max(size, 1)
    assert layout["lam"][1] == n - m and layout["tau_hat"][1] == n and layout["e"][1] == m
    assert layout["V"][1] == 0 and layout["saturated"][1] == 0  # scalars
