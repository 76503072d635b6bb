"""The Exudyn engine against theory (eq. 13, the static influence line, the moving-force series)
and against the Hermite-FE reference engine (1e-3 relative RMS)."""

from __future__ import annotations

import dataclasses
import functools
import math
import sys

import numpy as np
import pytest

import engines
import estimator
import scenarios
from engines import EngineError, EngineUnavailable, TRUTH_CHANNELS
from engines.base import sample_times
from engines.reference import GRAVITY
from scenarios.runs import estimate_from_records

exudyn_engine = pytest.importorskip("engines.exudyn", reason="exudyn does not import")
ExudynEngine = exudyn_engine.ExudynEngine

TOL = 1e-3          # relative RMS difference to the reference engine (issue 3)


def rel_rms(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


@functools.lru_cache(maxsize=None)
def _engine() -> ExudynEngine:
    return ExudynEngine()


@functools.lru_cache(maxsize=None)
def _reference():
    return engines.get("reference")


def _scenario(name: str):
    if name == "smooth":
        return scenarios.Scenario()
    if name.startswith("paper-"):
        return scenarios.paper(name[-1], seed=1)
    if name == "off-grid":     # kinks between solver steps: 20 m / 7.3 m/s is not a whole step
        return dataclasses.replace(scenarios.paper("C", seed=1), passes=(scenarios.Pass(7.3, 0.0),))
    if name == "free-vibration":   # long departure: the deck rings down, damping 5 %
        return scenarios.Scenario(departure_length_m=25.0, passes=(scenarios.Pass(12.0, 0.0),),
                                  bridge=scenarios.Bridge(damping_ratio=0.05))
    raise KeyError(name)


@functools.lru_cache(maxsize=None)
def _pair(name: str, pass_index: int = 0):
    sc = _scenario(name)
    return sc, _engine().simulate(sc, pass_index), _reference().simulate(sc, pass_index)


# ---------------------------------------------------------------------------------- frequencies
def test_frequencies_match_eq13_and_the_fe_reference():
    sc = scenarios.paper("C", seed=1)
    f = _engine().natural_frequencies_hz(sc, 2)
    for j in (1, 2):
        assert abs(f[j - 1] / sc.bridge.natural_frequency_hz(j) - 1) < 1e-4
    # the ANCF cable and the Hermite beam share shape functions: the same discrete frequencies
    np.testing.assert_allclose(f, _reference().natural_frequencies_hz(sc, 2), rtol=1e-6)


def test_axial_modes_are_not_counted_as_bending_modes():
    # EA = 7e8 N puts the first axial mode (about 3.8 Hz) between f1 and f2
    sc = scenarios.Scenario(bridge=scenarios.Bridge(n_elements=10))
    f = ExudynEngine(axial_stiffness_N=7e8).natural_frequencies_hz(sc, 3)
    np.testing.assert_allclose(f, _reference().natural_frequencies_hz(sc, 3), rtol=1e-6)
    with pytest.raises(ValueError, match="count"):
        _engine().natural_frequencies_hz(sc, 0)


# ---------------------------------------------------------------------------------- the record
def test_record_has_every_channel_at_the_sensor_times():
    sc, rec, ref = _pair("paper-C")
    np.testing.assert_array_equal(rec.t, sample_times(sc, 0))
    np.testing.assert_allclose(rec.x, -sc.approach_length_m + 10.0 * rec.t, atol=1e-12)
    for name in TRUTH_CHANNELS:
        assert rec.truth[name].shape == rec.t.shape, name
        assert np.all(np.isfinite(rec.truth[name])), name
    assert rec.acc.shape == rec.t.shape
    assert rec.truth["beam_disp"].shape == (rec.truth["beam_t"].size, sc.bridge.n_elements + 1)
    np.testing.assert_allclose(rec.truth["beam_x"], ref.truth["beam_x"])
    np.testing.assert_array_equal(rec.truth["lift_off"], 0.0)
    meta = rec.meta
    assert meta["engine"] == "exudyn" and "exudyn" in meta["versions"]
    assert meta["settings"]["spectral_radius"] == _engine().spectral_radius
    assert meta["solver_step_s"] == pytest.approx(1e-3)
    assert meta["vehicle_mass_kg"] == 1000.0 and meta["wall_time_s"] > 0
    assert meta["newton_tolerance_N"] > 0 and len(meta["restarts_at_s"]) == 2
    assert meta["extrapolated"] is True and "Richardson" in meta["integrator"]


def test_nodal_displacements_follow_the_reference():
    _, rec, ref = _pair("paper-C")
    np.testing.assert_allclose(rec.truth["beam_t"], ref.truth["beam_t"], atol=1e-12)
    d, d_ref = rec.truth["beam_disp"], ref.truth["beam_disp"]
    assert np.max(np.abs(d[:, [0, -1]])) < 1e-9                  # the supports stay put
    assert rel_rms(d[:, 1:-1], d_ref[:, 1:-1]) < TOL


def test_rest_on_the_smooth_approach_and_newtons_law_for_the_body():
    sc, rec, _ = _pair("smooth")
    before = rec.x < 0
    m = sc.vehicle.mass_kg
    assert np.max(np.abs(rec.acc[before])) < 1e-9
    assert np.max(np.abs(rec.truth["vehicle_disp"][before])) < 1e-12
    np.testing.assert_allclose(rec.truth["contact_force"][before], -m * GRAVITY, rtol=1e-9)
    # massless wheel: the body feels exactly the suspension force, m u'' = -(F + m g)
    np.testing.assert_allclose(m * rec.acc, -(rec.truth["contact_force"] + m * GRAVITY),
                               atol=1e-6 * m * GRAVITY)
    # the wheel follows the deck: w = u_b + R (R = 0 here), and u_b = 0 off the deck
    np.testing.assert_allclose(rec.truth["contact_disp"], rec.truth["bridge_disp"], atol=1e-9)
    assert np.max(np.abs(rec.truth["bridge_disp"][(rec.x < 0) | (rec.x > sc.bridge.span_m)])) == 0.0


def test_contact_point_carries_the_roughness():
    sc, rec, _ = _pair("paper-C")
    np.testing.assert_allclose(rec.truth["contact_disp"] - rec.truth["bridge_disp"],
                               sc.roughness.height(rec.x), atol=1e-9)
    # the record starts in static equilibrium over R(x0) at rest
    assert rec.truth["vehicle_disp"][0] == pytest.approx(sc.roughness.height(np.array([rec.x[0]]))[0])
    assert rec.truth["vehicle_vel"][0] == 0.0


# ---------------------------------------------------------------------------------- theory
def _moving_force_midspan(bridge, force, v, t, alpha, beta, modes=12):
    """Midspan deflection of a simply supported Rayleigh-damped beam under a constant force moving
    at speed v, from rest at t = 0 when the force enters (modal series, eq. 13 frequencies)."""
    L, EI, mbar = bridge.span_m, bridge.flexural_rigidity_N_m2, bridge.mass_per_length_kg_m
    u = np.zeros_like(t)
    for j in range(1, modes + 1):
        w = (j * math.pi / L) ** 2 * math.sqrt(EI / mbar)
        xi = alpha / (2 * w) + beta * w / 2
        om = j * math.pi * v / L
        amp = 2 * force / (mbar * L) / (w ** 2 - om ** 2 + 2j * xi * w * om)
        forced = (amp * np.exp(1j * om * t)).imag
        q0, dq0 = amp.imag, (1j * om * amp).imag
        wd = w * math.sqrt(1 - xi ** 2)
        c2 = (-dq0 - xi * w * q0) / wd
        free = np.exp(-xi * w * t) * (-q0 * np.cos(wd * t) + c2 * np.sin(wd * t))
        u += (forced + free) * math.sin(j * math.pi / 2)
    return u


def _soft_vehicle_scenario(bridge, speed):
    # a suspension so soft that the wheel passes the weight -m g and nothing else
    return scenarios.Scenario(bridge=bridge, vehicle=scenarios.Vehicle(1000.0, 1e-3, 1e-3),
                              passes=(scenarios.Pass(speed, 0.0),), approach_length_m=0.5,
                              departure_length_m=0.5)


def test_moving_constant_force_matches_the_closed_form():
    sc = _soft_vehicle_scenario(scenarios.Bridge(), 10.0)
    rec = _engine().simulate(sc, 0)
    np.testing.assert_allclose(rec.truth["contact_force"], -1000.0 * GRAVITY, rtol=1e-6)
    on = (rec.x >= 0) & (rec.x <= sc.bridge.span_m)
    exact = _moving_force_midspan(sc.bridge, -1000.0 * GRAVITY, 10.0, rec.t[on] - 0.05,
                                  rec.meta["rayleigh_alpha"], rec.meta["rayleigh_beta"])
    assert rel_rms(rec.truth["midspan_disp"][on], exact) < TOL


def test_slow_crossing_of_a_stiff_deck_follows_the_static_influence_line():
    bridge = scenarios.Bridge(flexural_rigidity_N_m2=3.3e11, damping_ratio=0.3)
    rec = _engine().simulate(_soft_vehicle_scenario(bridge, 5.0), 0)
    L, EI = bridge.span_m, bridge.flexural_rigidity_N_m2
    a = np.clip(rec.x, 0.0, L)
    a = np.minimum(a, L - a)                                      # load's distance to a support
    static = -1000.0 * GRAVITY * a * (3 * L ** 2 - 4 * a ** 2) / (48 * EI)
    mid = rec.truth["midspan_disp"]
    assert mid.min() == pytest.approx(static.min(), rel=1e-3)     # P L^3 / (48 EI)
    assert np.max(np.abs(mid - static)) < 0.02 * abs(static.min())


# ---------------------------------------------------------------------------------- cross-engine
@pytest.mark.parametrize("name", ["smooth", "paper-A", "paper-C", "paper-E"])
def test_agrees_with_the_reference_engine(name):
    _, rec, ref = _pair(name)
    assert rel_rms(rec.acc, ref.acc) < TOL
    assert rel_rms(rec.truth["midspan_disp"], ref.truth["midspan_disp"]) < TOL
    assert rel_rms(rec.truth["contact_force"], ref.truth["contact_force"]) < TOL
    assert rel_rms(rec.truth["vehicle_disp"], ref.truth["vehicle_disp"]) < TOL


def test_second_pass_with_added_mass_agrees():
    sc, rec, ref = _pair("paper-C", 1)
    assert rec.meta["vehicle_mass_kg"] == 1100.0
    # at rest over R(x0), only the damper sees the road's slope: F = -m g - c v R'(x0)
    slope0 = sc.roughness.slope(np.array([rec.x[0]]))[0]
    assert rec.truth["contact_force"][0] == pytest.approx(
        -1100.0 * GRAVITY - sc.vehicle.damping_N_s_m * 10.0 * slope0, rel=1e-9)
    assert rel_rms(rec.acc, ref.acc) < TOL
    assert rel_rms(rec.truth["midspan_disp"], ref.truth["midspan_disp"]) < TOL


def test_kinks_between_solver_steps_and_free_vibration_agree():
    for name in ("off-grid", "free-vibration"):
        sc, rec, ref = _pair(name)
        assert rel_rms(rec.acc, ref.acc) < TOL, name
        assert rel_rms(rec.truth["midspan_disp"], ref.truth["midspan_disp"]) < TOL, name
    # the deck rings down after the crossing as the reference's exact Rayleigh damping says
    after = rec.x > sc.bridge.span_m + 1.0
    assert rel_rms(rec.truth["midspan_disp"][after], ref.truth["midspan_disp"][after]) < TOL


def test_a_finer_solver_step_is_honoured():
    sc = dataclasses.replace(scenarios.paper("C", seed=1), approach_length_m=1.0,
                             departure_length_m=1.0, passes=(scenarios.Pass(25.0, 0.0),),
                             solver_step_s=5e-4)
    rec = _engine().simulate(sc, 0)
    ref = _reference().simulate(sc, 0)
    assert rec.meta["solver_step_s"] == pytest.approx(5e-4)
    np.testing.assert_array_equal(rec.t, sample_times(sc, 0))
    assert rel_rms(rec.acc, ref.acc) < TOL
    with pytest.raises(ValueError, match="solver_step_s"):
        _engine().simulate(dataclasses.replace(sc, solver_step_s=3e-4), 0)


def test_crosscheck_convergence_study_covers_exudyn():
    """`vbi crosscheck --convergence` steps Exudyn at the sensor step and half of it: halving the
    step brings the (extrapolated) acceleration at least 4x closer to the reference engine."""
    from scenarios.commands import crosscheck

    rows = crosscheck._convergence({"exudyn": _engine()}, progress_factory=None)
    assert [r["step_s"] for r in rows] == pytest.approx([1e-3, 5e-4])
    assert rows[0]["acc"] < TOL and rows[1]["acc"] < rows[0]["acc"] / 4


# ---------------------------------------------------------------------------------- estimator
def _err2(sc, records) -> float:
    est = estimate_from_records(sc, records)
    true = sc.roughness.height(est.x)
    return estimator.profile_errors(est.x, est.roughness, true, sc.bridge.span_m)["err2"]


def test_the_estimate_from_exudyn_records_matches_the_reference_engine():
    # issue 3: Table 4's err2 from Exudyn's records within 0.05 percentage points of the
    # reference's. The estimator amplifies slow acceleration errors about a hundredfold; class A
    # (the smallest roughness) is the most sensitive (a loose Newton tolerance showed there first)
    (sc, e1, r1), (_, e2, r2) = _pair("paper-A", 0), _pair("paper-A", 1)
    err2_ref = _err2(sc, [r1, r2])
    assert abs(_err2(sc, [e1, e2]) - err2_ref) < 0.05e-2


def test_richardson_extrapolation_removes_an_h_squared_error():
    n = 40
    k = np.arange(n + 1)
    exact = np.sin(0.1 * k)
    error = 1e-3 * np.cos(0.05 * k)                     # smooth leading error term at step h
    fine = {"a": exact + error, "b": np.column_stack([exact, 2 * exact]) + error[:, None]}
    coarse = {"a": (exact + 4 * error)[::2],
              "b": (np.column_stack([exact, 2 * exact]) + 4 * error[:, None])[::2]}
    out = exudyn_engine._richardson(fine, coarse)
    np.testing.assert_allclose(out["a"][::2], exact[::2], atol=1e-15)
    np.testing.assert_allclose(out["a"], exact, atol=1e-3 * 1e-4)   # spline between the 2h rows
    np.testing.assert_allclose(out["b"], np.column_stack([exact, 2 * exact]), atol=1e-7)
    # an error that starts at a kink (row 21, the first row past it) stays out of the rows before
    kinked = np.where(k > 20, 1e-3 * (k - 20.0), 0.0)
    segment = (k > 20).astype(int)
    out = exudyn_engine._richardson({"a": exact + kinked}, {"a": (exact + 4 * kinked)[::2]},
                                    segment)
    np.testing.assert_array_equal(out["a"][:21], exact[:21])
    np.testing.assert_allclose(out["a"], exact, atol=1e-12)
    with pytest.raises(EngineError, match="Richardson"):
        exudyn_engine._richardson({"a": exact}, {"a": exact[::3]})


def test_without_extrapolation_the_plain_run_is_returned():
    sc = dataclasses.replace(scenarios.paper("C", seed=1), approach_length_m=1.0,
                             departure_length_m=1.0, passes=(scenarios.Pass(10.0, 0.0),))
    plain = ExudynEngine(extrapolate=False).simulate(sc, 0)
    rec = _engine().simulate(sc, 0)
    ref = _reference().simulate(sc, 0)
    assert plain.meta["extrapolated"] is False and "Richardson" not in plain.meta["integrator"]
    # O(h^2) at h = 1 ms (2.1e-4), ten times smaller once extrapolated (2.1e-5)
    assert rel_rms(rec.acc, ref.acc) < 0.2 * rel_rms(plain.acc, ref.acc) < 0.2 * TOL
    assert (rel_rms(rec.truth["midspan_disp"], ref.truth["midspan_disp"])
            < 0.3 * rel_rms(plain.truth["midspan_disp"], ref.truth["midspan_disp"]))


# ---------------------------------------------------------------------------------- failures
def test_an_unconverged_solver_raises_with_time_and_reason():
    with pytest.raises(EngineError, match=r"t = 0\.\d+ s.*Newton"):
        ExudynEngine(newton_max_iterations=1).simulate(scenarios.paper("C", seed=1), 0)


def test_non_default_physics_and_bad_settings_are_refused():
    sc = dataclasses.replace(scenarios.Scenario(), physics=scenarios.Physics(convective_term=False))
    with pytest.raises(ValueError, match="convective_term"):
        _engine().simulate(sc, 0)
    with pytest.raises(ValueError, match="spectral_radius"):
        ExudynEngine(spectral_radius=1.0)
    with pytest.raises(ValueError, match="newton_tolerance_N"):
        ExudynEngine(newton_tolerance_N=0.0)


def test_missing_exudyn_is_reported_with_the_install_command(monkeypatch):
    assert "exudyn" in engines.available()
    monkeypatch.setitem(sys.modules, "exudyn", None)          # `import exudyn` now fails
    with pytest.raises(EngineUnavailable, match=r"exudyn.*pip install exudyn"):
        engines.get("exudyn")
    assert "exudyn" not in engines.available()


@pytest.mark.parametrize("preset", ["golden-car", "vbi2d-two-axle"])
def test_multi_dof_vehicles_agree_with_the_reference(preset):
    # issue 14: body and axle accelerations and the midspan within 1e-3 relative RMS
    from scenarios.vehicles import preset as vehicle
    sc = dataclasses.replace(scenarios.paper("C", seed=1), vehicle=vehicle(preset))
    ref = engines.get("reference").simulate(sc, 1)
    rec = engines.get("exudyn").simulate(sc, 1)
    assert set(rec.channels) == set(ref.channels)
    for name in ref.channels:
        assert rel_rms(rec.channels[name], ref.channels[name]) < 1e-3, name
    assert rel_rms(rec.truth["midspan_disp"], ref.truth["midspan_disp"]) < 1e-3
    for c in ref.contact_names:
        assert rel_rms(rec.truth[f"contact_force/{c}"], ref.truth[f"contact_force/{c}"]) < 1e-3, c


def test_a_tyre_on_several_dofs_is_refused_by_name():
    from scenarios import LinearVehicle
    veh = LinearVehicle(dof_names=["heave", "pitch"], dof_kinds=["translation", "rotation"],
                        mass=[[1000.0, 0.0], [0.0, 800.0]], stiffness=[[0.0, 0.0], [0.0, 0.0]],
                        damping=[[0.0, 0.0], [0.0, 0.0]],
                        contacts=[{"name": "front", "coupling": [1.0, 1.2], "offset_m": 0.0,
                                   "stiffness_N_m": 5e4, "damping_N_s_m": 3e3},
                                  {"name": "rear", "coupling": [1.0, -1.3], "offset_m": -2.5,
                                   "stiffness_N_m": 5e4, "damping_N_s_m": 3e3}])
    sc = dataclasses.replace(scenarios.paper("C", seed=1), vehicle=veh)
    with pytest.raises(engines.UnsupportedFeature, match="contact 'front' acts on a combination"):
        engines.get("exudyn").simulate(sc, 0)
    engines.get("reference").simulate(sc, 0)             # the reference engine runs it


@pytest.mark.parametrize("case", ["two-spans-C", "damage-C", "elastic-bearings-C", "second-vehicle-C"])
def test_bridges_and_traffic_agree_with_the_reference(case):
    # issue 15: vehicle acceleration and the middle of every span within 1e-3
    from scenarios.commands.crosscheck import bridge_and_traffic_cases
    sc = bridge_and_traffic_cases()[case]
    ref = engines.get("reference").simulate(sc, 1)
    rec = engines.get("exudyn").simulate(sc, 1)
    assert rel_rms(rec.acc, ref.acc) < 1e-3
    for key in [k for k in ref.truth if k.startswith("span_mid_disp/")]:
        assert rel_rms(rec.truth[key], ref.truth[key]) < 1e-3, key


def test_no_python_runs_inside_the_solver():
    """Issue 18: the road under the wheels and their drive are symbolic user functions, so the
    solver calls no Python function during a pass (a Python PreStepUserFunction was called
    every step); the record still follows the reference."""
    calls, inside = [], []

    def count(frame, event, arg):          # Python calls made from inside Exudyn's C++ solver
        if event == "c_call" and getattr(arg, "__name__", "") == "SolveSystem":
            inside.append(True)
        elif event in ("c_return", "c_exception") and getattr(arg, "__name__", "") == "SolveSystem":
            inside.pop()
        elif event == "call" and inside:
            calls.append(frame.f_code.co_name)

    def solve(mbs, settings):
        sys.setprofile(count)
        try:
            return solve_dynamic(mbs, settings)
        finally:
            sys.setprofile(None)

    solve_dynamic = ExudynEngine._run_solver
    eng = ExudynEngine(extrapolate=False)
    eng._run_solver = solve
    sc = dataclasses.replace(_scenario("paper-C"), approach_length_m=2.0, departure_length_m=1.0)
    rec = eng.simulate(sc, 0)
    assert rec.t.size > 2000 and calls == []
    ref = engines.get("reference").simulate(sc, 0)
    assert rel_rms(rec.acc, ref.acc) < 1e-3
