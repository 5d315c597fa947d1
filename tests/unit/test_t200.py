"""T200 thruster model against Blue Robotics' published table, and the supply limit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rovpilot.vehicle import supply, t200

VOLTAGES = (10.0, 12.0, 14.0, 16.0, 18.0, 20.0)

# Stated tolerances of the fitted model against the CSV (every row, both directions):
THRUST_MAX_ERROR_N = 2.0  # worst point; <= 4.2 % of full-scale thrust
THRUST_RMS_ERROR_N = 0.75
THRUST_REL_ERROR = 0.06  # points with |F| >= 10 N
CURRENT_MAX_ERROR_A = 1.0
CURRENT_RMS_ERROR_A = 0.3
CURRENT_REL_ERROR = 0.05  # points with I >= 5 A


@pytest.fixture(scope="module")
def table() -> dict[str, np.ndarray]:
    return t200.read_table()  # the packaged copy, through importlib.resources


def rows_at(table: dict[str, np.ndarray], volt: float, sign: float) -> dict[str, np.ndarray]:
    keep = (table["voltage_v"] == volt) & (sign * (table["pwm_us"] - 1500.0) > 0.0)
    return {k: v[keep] for k, v in table.items()}


# --- the stored table is what the data give ----------------------------------------------

def test_stored_table_is_reproduced_by_the_fit() -> None:
    fits = t200.fit_from_csv()
    assert [f.row[0] for f in fits] == list(VOLTAGES)
    stored = np.array(t200.T200_TABLE)
    fitted = np.array([f.row for f in fits])
    assert stored.shape == fitted.shape == (6, len(t200.TABLE_COLUMNS))
    np.testing.assert_allclose(stored, fitted, rtol=2e-6, atol=0.0)


def test_fit_reports_its_residuals() -> None:
    for fit in t200.fit_from_csv():
        assert max(fit.thrust_max_error_n) <= THRUST_MAX_ERROR_N
        assert max(fit.current_max_error_a) <= CURRENT_MAX_ERROR_A


def test_fit_rejects_a_bad_file(tmp_path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("voltage_v,pwm_us,force_n\n16,1500,0\n", encoding="utf-8")
    with pytest.raises(ValueError, match=r"missing column.*current_a"):
        t200.fit_from_csv(bad)
    bad.write_text("voltage_v,pwm_us,current_a,force_n\n16,1500,x,0\n", encoding="utf-8")
    with pytest.raises(ValueError, match="non-numeric"):
        t200.read_table(bad)


# --- curves against the CSV ------------------------------------------------------------------

@pytest.mark.parametrize("volt", VOLTAGES)
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["forward", "reverse"])
def test_thrust_curve_matches_csv(table, volt: float, sign: float) -> None:
    rows = rows_at(table, volt, sign)
    model = t200.thrust_from_pwm(rows["pwm_us"], volt)
    err = model - rows["force_n"]
    assert np.all(np.sign(model[model != 0.0]) == sign)
    assert np.abs(err).max() <= THRUST_MAX_ERROR_N
    assert np.sqrt(np.mean(err**2)) <= THRUST_RMS_ERROR_N
    big = np.abs(rows["force_n"]) >= 10.0
    assert np.max(np.abs(err[big]) / np.abs(rows["force_n"][big])) <= THRUST_REL_ERROR


@pytest.mark.parametrize("volt", VOLTAGES)
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["forward", "reverse"])
def test_current_curve_matches_csv(table, volt: float, sign: float) -> None:
    rows = rows_at(table, volt, sign)
    model = t200.current_from_thrust(rows["force_n"], volt)
    err = model - rows["current_a"]
    assert np.abs(err).max() <= CURRENT_MAX_ERROR_A
    assert np.sqrt(np.mean(err**2)) <= CURRENT_RMS_ERROR_A
    big = rows["current_a"] >= 5.0
    assert np.max(np.abs(err[big]) / rows["current_a"][big]) <= CURRENT_REL_ERROR


def test_no_idle_current_at_stop(table) -> None:
    stop = table["pwm_us"] == 1500.0
    assert np.all(table["current_a"][stop] == 0.0)
    assert t200.current_from_thrust(0.0, 16.0) == 0.0


# --- published figures (Blue Robotics 2019) -------------------------------------------------

@pytest.mark.parametrize(("volt", "fwd", "rev", "amps"),
                         [(16.0, 51.4, 39.9, 24.0), (12.0, 36.4, 28.6, 17.0)])
def test_published_figures(volt: float, fwd: float, rev: float, amps: float) -> None:
    f_fwd, f_rev = t200.thrust_limits(volt)
    assert f_fwd == pytest.approx(fwd, rel=0.01)
    assert f_rev == pytest.approx(rev, rel=0.01)
    assert t200.current_from_thrust(f_fwd, volt) == pytest.approx(amps, abs=1.0)
    assert t200.current_from_thrust(-f_rev, volt) == pytest.approx(amps, abs=1.0)


def test_limits_are_full_throttle_and_grow_with_voltage() -> None:
    volts = np.linspace(10.0, 20.0, 41)
    lims = np.array([t200.thrust_limits(v) for v in volts])
    assert np.all(lims > 0.0)
    assert np.all(np.diff(lims, axis=0) > 0.0)
    assert np.all(lims[:, 1] < lims[:, 0])  # reverse is weaker
    for v, (f_fwd, f_rev) in zip(volts, lims, strict=True):
        assert t200.thrust_from_pwm(1900.0, v) == pytest.approx(f_fwd, rel=1e-12)
        assert t200.thrust_from_pwm(1100.0, v) == pytest.approx(-f_rev, rel=1e-12)
        assert t200.pwm_from_thrust(f_fwd, v) == pytest.approx(1900.0, abs=1e-9)
        assert t200.pwm_from_thrust(-f_rev, v) == pytest.approx(1100.0, abs=1e-9)


# --- inverse, dead band, clamping, interpolation ---------------------------------------------

def dead_band(volt: float) -> tuple[float, float]:
    """(forward, reverse) dead band (us) at ``volt``, interpolated from the stored table."""
    table = np.array(t200.T200_TABLE)
    fwd, rev = (table[:, t200.TABLE_COLUMNS.index(name)] for name in ("d_fwd", "d_rev"))
    return float(np.interp(volt, table[:, 0], fwd)), float(np.interp(volt, table[:, 0], rev))


@pytest.mark.parametrize("volt", [10.0, 11.3, 12.0, 14.5, 16.0, 17.9, 20.0])
def test_inverse_of_forward_outside_dead_band(volt: float) -> None:
    d_fwd, d_rev = dead_band(volt)
    pwm = np.linspace(1100.0, 1900.0, 3201)
    outside = (pwm >= 1500.0 + d_fwd + 1.0) | (pwm <= 1500.0 - d_rev - 1.0)
    back = t200.pwm_from_thrust(t200.thrust_from_pwm(pwm[outside], volt), volt)
    assert np.abs(back - pwm[outside]).max() < 1e-6  # closed form: far inside 1 us


@settings(max_examples=200, deadline=None)
@given(pwm=st.floats(1100.0, 1900.0), volt=st.floats(8.0, 22.0))
def test_inverse_property(pwm: float, volt: float) -> None:
    d_fwd, d_rev = dead_band(volt)
    force = t200.thrust_from_pwm(pwm, volt)
    back = t200.pwm_from_thrust(force, volt)
    if pwm >= 1500.0 + d_fwd + 1.0 or pwm <= 1500.0 - d_rev - 1.0:
        assert abs(back - pwm) <= 1.0
    elif 1500.0 - d_rev <= pwm <= 1500.0 + d_fwd:
        assert force == 0.0
        assert back == 1500.0


def test_dead_band_and_small_thrust() -> None:
    d_fwd, d_rev = dead_band(16.0)
    assert 25.0 < d_fwd < 50.0 and 25.0 < d_rev < 50.0
    inside = np.linspace(1500.0 - d_rev + 1e-9, 1500.0 + d_fwd - 1e-9, 50)
    assert np.all(t200.thrust_from_pwm(inside, 16.0) == 0.0)
    assert t200.pwm_from_thrust(0.0, 16.0) == 1500.0
    assert t200.pwm_from_thrust(1e-3, 16.0) == 1500.0
    assert t200.pwm_from_thrust(-1e-3, 16.0) == 1500.0
    assert t200.pwm_from_thrust(1.0, 16.0) > 1500.0 + d_fwd
    assert t200.pwm_from_thrust(-1.0, 16.0) < 1500.0 - d_rev


def test_clamping_and_monotone() -> None:
    assert t200.pwm_from_thrust(500.0, 16.0) == 1900.0
    assert t200.pwm_from_thrust(-500.0, 16.0) == 1100.0
    assert t200.thrust_from_pwm(2100.0, 16.0) == t200.thrust_from_pwm(1900.0, 16.0)
    assert t200.thrust_from_pwm(900.0, 16.0) == t200.thrust_from_pwm(1100.0, 16.0)
    f = t200.thrust_from_pwm(np.arange(1100.0, 1901.0), 14.8)
    assert np.all(np.diff(f) >= 0.0)
    assert f[0] < 0.0 < f[-1]


def test_voltage_interpolation_and_clamping() -> None:
    table = np.array(t200.T200_TABLE)
    mid = 0.5 * (table[1] + table[2])  # 13 V
    c_fwd, p_fwd, c_rev, p_rev = t200.current_coefficients(13.0)
    assert (c_fwd, p_fwd, c_rev, p_rev) == pytest.approx(tuple(mid[7:]), rel=1e-12)
    assert t200.current_coefficients(16.0) == pytest.approx(tuple(table[3, 7:]), rel=1e-12)
    assert t200.thrust_limits(5.0) == t200.thrust_limits(10.0)
    assert t200.thrust_limits(30.0) == t200.thrust_limits(20.0)
    c, p = t200.current_coefficients(15.3)[:2]
    assert t200.current_from_thrust(20.0, 15.3) == pytest.approx(c * 20.0**p, rel=1e-12)


def test_vectorised_and_scalar() -> None:
    pwm = np.array([[1100.0, 1500.0], [1700.0, 1900.0]])
    volts = np.array([12.0, 16.0])
    f = t200.thrust_from_pwm(pwm, volts)
    assert f.shape == (2, 2)
    assert f[1, 1] == t200.thrust_from_pwm(1900.0, 16.0)
    assert f[1, 0] == t200.thrust_from_pwm(1700.0, 12.0)
    assert isinstance(t200.thrust_from_pwm(1700.0, 16.0), float)
    assert isinstance(t200.pwm_from_thrust(10.0, 16.0), float)
    assert isinstance(t200.current_from_thrust(10.0, 16.0), float)
    assert t200.pwm_from_thrust([10.0, -10.0], 16.0).shape == (2,)
    assert t200.current_from_thrust(np.zeros(8), 16.0).shape == (8,)


@pytest.mark.parametrize("call", [
    lambda: t200.thrust_from_pwm(float("nan"), 16.0),
    lambda: t200.thrust_from_pwm(1600.0, float("nan")),
    lambda: t200.pwm_from_thrust([1.0, float("inf")], 16.0),
    lambda: t200.current_from_thrust(float("nan"), 16.0),
    lambda: t200.thrust_limits(float("nan")),
    lambda: t200.current_coefficients(float("inf")),
])
def test_bad_inputs_raise(call) -> None:
    with pytest.raises(ValueError, match="must be finite"):
        call()


# --- supply-current limit --------------------------------------------------------------------

def test_supply_limit_scales_to_the_limit_exactly() -> None:
    f = np.array([40.0, -30.0, 20.0, -10.0, 5.0, 0.0, 35.0, -38.0])
    for volt in (12.0, 14.8, 16.0, 19.0):
        for limit in (5.0, 25.0, 60.0):
            res = supply.limit_supply_current(f, volt, limit)
            requested = float(np.sum(t200.current_from_thrust(f, volt)))
            assert requested > limit
            assert 0.0 < res.scale < 1.0
            np.testing.assert_allclose(res.thrust_scaled, res.scale * f, rtol=1e-15)
            actual = float(np.sum(t200.current_from_thrust(res.thrust_scaled, volt)))
            assert abs(actual - limit) <= 1e-6
            assert abs(res.current_total - limit) <= 1e-6


def test_supply_limit_untouched_below_the_limit() -> None:
    f = np.array([4.0, -3.0, 2.0, 0.0])
    res = supply.limit_supply_current(f, 16.0, 25.0)
    assert res.scale == 1.0
    np.testing.assert_array_equal(res.thrust_scaled, f)
    assert res.current_total == pytest.approx(float(np.sum(t200.current_from_thrust(f, 16.0))))
    zero = supply.limit_supply_current(np.full(8, 50.0), 16.0, 0.0)
    assert zero.scale == 0.0 and np.all(zero.thrust_scaled == 0.0)


@settings(max_examples=100, deadline=None)
@given(thrust=st.lists(st.floats(-40.0, 50.0), min_size=1, max_size=8),
       volt=st.floats(10.0, 20.0), limit=st.floats(0.5, 100.0))
def test_supply_limit_property(thrust: list[float], volt: float, limit: float) -> None:
    f = np.array(thrust)
    res = supply.limit_supply_current(f, volt, limit)
    requested = float(np.sum(t200.current_from_thrust(f, volt)))
    actual = float(np.sum(t200.current_from_thrust(res.thrust_scaled, volt)))
    if requested <= limit:
        assert res.scale == 1.0 and actual == pytest.approx(requested)
    else:
        assert 0.0 < res.scale < 1.0
        assert abs(actual - limit) <= 1e-6


def test_common_scale_compiles_with_numba() -> None:
    numba = pytest.importorskip("numba")
    compiled = numba.njit(cache=False)(supply.common_scale)
    args = (30.0, 1.57, 20.0, 1.65, 25.0)
    assert compiled(*args) == pytest.approx(supply.common_scale(*args), rel=1e-14)


def test_supply_limit_bad_inputs() -> None:
    with pytest.raises(ValueError, match="1-D"):
        supply.limit_supply_current(np.zeros((2, 4)), 16.0, 25.0)
    with pytest.raises(ValueError, match="finite"):
        supply.limit_supply_current([1.0, float("nan")], 16.0, 25.0)
    with pytest.raises(ValueError, match="limit_a"):
        supply.limit_supply_current([1.0], 16.0, -1.0)


def test_array_and_scalar_voltage_agree() -> None:
    volts = np.linspace(8.0, 22.0, 57)
    pwm = np.full_like(volts, 1750.0)
    together = t200.thrust_from_pwm(pwm, volts)
    one_by_one = np.array([t200.thrust_from_pwm(1750.0, v) for v in volts])
    np.testing.assert_allclose(together, one_by_one, rtol=1e-14)
    currents = t200.current_from_thrust(-20.0, volts)
    np.testing.assert_allclose(currents, [t200.current_from_thrust(-20.0, v) for v in volts],
                               rtol=1e-14)


def test_read_table_accepts_str_paths_and_reports_missing_files(tmp_path) -> None:
    good = tmp_path / "t200.csv"
    good.write_text(t200.default_data_path().read_text(encoding="utf-8"), encoding="utf-8")
    assert t200.read_table(str(good))["pwm_us"].shape == (1206,)
    with pytest.raises(ValueError, match="cannot read the T200 table"):
        t200.read_table(tmp_path / "missing.csv")
