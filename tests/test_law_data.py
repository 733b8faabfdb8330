"""The control step's records (nsppc.control.ppc.law_data, law_work, records): every field made, one layout."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from numba import types

from nsppc.control.ppc.law_data import (
    DIAGNOSTICS,
    GAINS_SCHEMA,
    RESET_GAINS,
    diagnostics_layout,
    gains_record,
    outputs_record,
)
from nsppc.control.ppc.law_work import WORK_FIELDS
from nsppc.control.ppc.params import PPCParams, law_gain_names
from nsppc.errors import ControllerError
from nsppc.numerics.records import Field


def test_new_work_makes_every_work_array_with_its_number_of_dimensions() -> None:
    """Run uncompiled, where a record is a plain object: the constructor's fields are exactly WORK_FIELDS, and the
    basis kernels' own record (``basis``, checked field by field in the same way)."""
    script = (
        "import json; from nsppc.control.ppc.law_work import new_work; work = new_work(7, 3); "
        "basis = {k: list(v.shape) for k, v in vars(work.basis).items()}; "
        "print(json.dumps({'work': {k: v.ndim for k, v in vars(work).items() if k != 'basis'}, 'basis': basis}))"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], env={**os.environ, "NUMBA_DISABLE_JIT": "1"},
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    made = json.loads(result.stdout.strip().splitlines()[-1])
    assert made["work"] == WORK_FIELDS
    n, m = 7, 3
    assert made["basis"] == {
        "At": [m, n], "column": [n], "B": [m, n - m], "Pt": [m, n], "G": [m, m], "V": [m, m], "eig_work": [m, m],
        "H": [m, m], "x": [m], "h": [m],
    }  # fmt: skip


def test_the_diagnostics_layout_is_contiguous_and_sized_by_the_task() -> None:
    n, m = 7, 3
    layout = diagnostics_layout(n, m)
    start = 0
    for name, (first, size) in layout.items():
        assert first == start, name
        start += max(size, 1)
    assert layout["lam"][1] == n - m and layout["tau_hat"][1] == n and layout["e"][1] == m
    assert layout["V"][1] == 0 and layout["saturated"][1] == 0  # scalars


def test_the_gains_record_holds_the_params_law_gains_and_every_reset_gain_by_name() -> None:
    """The params' ``law_gain`` fields enter the record under their own names, as given; a reset array is held."""
    params = PPCParams(k1=7.5, kp_rate=12.0)
    reset = {name: _example(field) for name, field in RESET_GAINS.items()}
    gains = gains_record(params, **reset)
    assert law_gain_names() == ("k1", "kp_rate")
    assert gains._fields == tuple(GAINS_SCHEMA) == (*law_gain_names(), *RESET_GAINS)
    assert (gains.k1, gains.kp_rate) == (7.5, 12.0) and type(gains.k1) is float
    assert gains.Kv is reset["Kv"]  # the reaction writes the posture stiffness in place
    assert type(gains.observer) is int and type(gains.fixed_kp) is bool


def test_a_gains_record_missing_a_reset_gain_or_with_an_unknown_one_is_refused_by_name() -> None:
    reset = {name: _example(field) for name, field in RESET_GAINS.items()}
    del reset["decay"]
    with pytest.raises(ControllerError, match=r"missing \['decay'\], not gains \['decayy'\]"):
        gains_record(PPCParams(), **reset, decayy=1.0)


def test_a_law_gain_of_the_params_is_checked_with_its_unit() -> None:
    with pytest.raises(ControllerError, match=r"kp_rate must be > 0 \[1/s\], got 0.0"):
        PPCParams(kp_rate=0.0)


def test_the_outputs_record_names_every_diagnostic_and_views_the_diagnostics_vector() -> None:
    n, m = 7, 3
    layout = diagnostics_layout(n, m)
    vector = np.zeros(sum(max(size, 1) for _, size in layout.values()))
    tau, tau_null = np.zeros(n), np.zeros(n)
    out = outputs_record(tau, tau_null, vector, n, m)
    assert out._fields == ("tau", "tau_null", *DIAGNOSTICS)
    out.margin[0], out.tau_hat[2] = 0.25, -3.0
    assert vector[layout["margin"][0]] == 0.25 and vector[layout["tau_hat"][0] + 2] == -3.0
    assert out.tau is tau and out.lam.shape == (n - m,)


def _example(field: Field) -> object:
    """A value of a schema field's type (its contents do not matter here)."""
    kind = field.type
    if isinstance(kind, types.Array):
        return np.zeros((2,) * kind.ndim)
    return {types.boolean: True, types.int64: 1, types.float64: 1.0}[kind]


def test_a_schema_field_of_a_type_the_records_do_not_convert_is_refused() -> None:
    from nsppc.numerics.records import any_vector, tuple_value

    with pytest.raises(TypeError, match="not supported"):
        tuple_value(Field(any_vector, "a view of any layout"), np.zeros(3))
