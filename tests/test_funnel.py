"""The funnel (eq. 19) and the centred error transformation (eqs. 20–24)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nsppc import FunnelError, FunnelSpec


def test_rho_and_its_derivatives() -> None:
    funnel = FunnelSpec(rho_inf=0.01, decay=2.0, rho0=0.5).start(1.0, np.array([0.2]))
    rho, rho_dot, rho_ddot = funnel.rho(1.0)
    assert rho[0] == pytest.approx(0.5)
    assert funnel.rho(100.0)[0][0] == pytest.approx(0.01)
    h = 1e-6
    for t in (1.0, 1.7):
        r_p, rd_p, _ = funnel.rho(t + h)
        r_m, rd_m, _ = funnel.rho(t - h)
        _, rd, rdd = funnel.rho(t)
        assert (r_p - r_m)[0] / (2 * h) == pytest.approx(rd[0], rel=1e-6)
        assert (rd_p - rd_m)[0] / (2 * h) == pytest.approx(rdd[0], rel=1e-6)
    assert rho_dot[0] < 0 < rho_ddot[0]


@settings(max_examples=200, deadline=None)
@given(delta=st.floats(0.05, 1.0), e0=st.floats(-1.0, 1.0), u=st.floats(-0.999, 0.999))
def test_transform_is_centred_finite_inside_and_its_slope_is_its_derivative(delta: float, e0: float, u: float) -> None:
    funnel = FunnelSpec(rho_inf=0.1, delta=delta, rho0=2.0).start(0.0, np.array([e0]))
    rho = np.array([0.3])
    xi0, slope0, _, _ = funnel.transform(np.zeros(1), rho)
    assert xi0[0] == pytest.approx(0.0, abs=1e-12)  # centred: zero error gives ξ = 0
    assert slope0[0] == pytest.approx((1 + delta) / delta)
    lower, upper = funnel.bounds(rho)
    e = np.array([lower[0] + (u + 1) / 2 * (upper[0] - lower[0])])  # strictly inside
    xi, slope, margin, inside = funnel.transform(e, rho)
    assert inside and margin > 0 and np.isfinite(xi[0])
    h = 1e-7 * rho[0]
    xp = funnel.transform(e + h, rho)[0][0]
    xm = funnel.transform(e - h, rho)[0][0]
    assert (xp - xm) / (2 * h) * rho[0] == pytest.approx(slope[0], rel=1e-4)
    assert slope[0] >= 2 / (1 + delta) - 1e-12  # ξ L̇ ξ >= 2|ξ|²/(1+δ) (paper, after eq. 40)


def test_branch_is_fixed_at_the_start_so_xi_is_continuous_through_zero() -> None:
    funnel = FunnelSpec(rho_inf=0.1, delta=0.5, rho0=1.0).start(0.0, np.array([0.4]))
    rho = np.array([1.0])
    es = np.linspace(-0.3, 0.3, 601)
    xis = np.array([funnel.transform(np.array([e]), rho)[0][0] for e in es])
    assert np.all(np.diff(xis) > 0) and np.max(np.abs(np.diff(xis))) < 0.01
    lower, upper = funnel.bounds(rho)
    assert lower[0] == pytest.approx(-0.5) and upper[0] == pytest.approx(1.0)
    negative = FunnelSpec(rho_inf=0.1, delta=0.5, rho0=1.0).start(0.0, np.array([-0.4]))
    lower, upper = negative.bounds(rho)
    assert lower[0] == pytest.approx(-1.0) and upper[0] == pytest.approx(0.5)


def test_paper_transform_has_an_offset_that_the_centred_one_removes() -> None:
    delta, rho_inf = 0.5, 0.01
    # paper eq. (23), branch e >= 0: ξ = ln((s+δ)/(1−s)); ξ = 0 at s = (1−δ)/2
    s_paper = (1 - delta) / 2
    assert np.log((s_paper + delta) / (1 - s_paper)) == pytest.approx(0.0)
    assert s_paper * rho_inf == pytest.approx(rho_inf * (1 - delta) / 2)
    funnel = FunnelSpec(rho_inf=rho_inf, delta=delta, rho0=rho_inf).start(0.0, np.array([0.0]))
    xi, _, _, _ = funnel.transform(np.array([s_paper * rho_inf]), np.array([rho_inf]))
    assert xi[0] > 0.5  # ours does not treat that offset as zero error


def test_outside_the_funnel_is_reported_and_stays_finite() -> None:
    funnel = FunnelSpec(rho_inf=0.1, delta=0.5, rho0=1.0).start(0.0, np.array([0.1]))
    xi, slope, margin, inside = funnel.transform(np.array([1.5]), np.array([1.0]))
    assert not inside and margin < 0
    assert np.isfinite(xi[0]) and np.isfinite(slope[0])


def test_auto_rho0_exceeds_the_error_and_fixed_rho0_too_small_raises() -> None:
    e0 = np.array([0.3, -0.2, 0.0])
    funnel = FunnelSpec(rho_inf=0.01, rho0_margin=1.5).start(0.0, e0)
    np.testing.assert_allclose(funnel.rho0, 0.01 + 1.5 * np.abs(e0))
    np.testing.assert_array_equal(funnel.sign, [1.0, -1.0, 1.0])
    with pytest.raises(FunnelError, match=r"rho0=0.25 is too small for error component 0 .*\|e\|=0.3"):
        FunnelSpec(rho_inf=0.01, rho0=0.25).start(0.0, e0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rho_inf": 0.0}, "rho_inf must be positive"),
        ({"rho_inf": -1.0}, "rho_inf must be positive"),
        ({"delta": 0.0}, r"delta must be in \(0, 1\]"),
        ({"delta": 1.5}, r"delta must be in \(0, 1\]"),
        ({"decay": -1.0}, "decay must be >= 0"),
        ({"rho0": 0.0}, "rho0 must be positive"),
        ({"rho0_margin": 1.0}, "rho0_margin must be > 1"),
    ],
)
def test_invalid_funnel_parameters(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(FunnelError, match=message):
        FunnelSpec(**kwargs)  # type: ignore[arg-type]
