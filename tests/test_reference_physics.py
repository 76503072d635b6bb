"""The reference engine against closed-form theory (not against snapshots of its own output)."""

import dataclasses
import math

import numpy as np
import pytest

import engines
import scenarios
from engines.reference import GRAVITY, BeamModel, ReferenceEngine
from scenarios import Bridge, Pass, Physics, Roughness, Scenario, Vehicle
from scenarios.report import rel_rms


def test_natural_frequencies_match_eq13():
    sc = scenarios.paper("C", seed=1)
    f = engines.get("reference").natural_frequencies_hz(sc, 2)
    for mode in (1, 2):
        exact = sc.bridge.natural_frequency_hz(mode)
        assert abs(f[mode - 1] / exact - 1) < 1e-4
    assert abs(sc.bridge.natural_frequency_hz(1) - 2.0839) < 1e-4     # eq. 13 (docs/design.md)


@pytest.mark.parametrize("n_elements, tolerance", [(4, 1e-9), (26, 1e-9), (25, 1e-4)])
def test_static_midspan_deflection_under_point_load(n_elements, tolerance):
    # Hermite elements are nodally exact for nodal point loads; with 25 elements the midspan
    # lies inside an element and the cubic interpolation misses the kink by ~1.6e-5.
    bridge = Bridge(n_elements=n_elements)
    beam = BeamModel(bridge)
    load = -1.0e5                                    # N, downward
    phi_mid, _ = beam.shapes_at(np.array([bridge.span_m / 2]))
    # static modal response q_j = phi_j P / w_j^2, all modes (mass-normalised modes)
    q = phi_mid[0] * load / beam.omega**2
    deflection = phi_mid[0] @ q
    exact = load * bridge.span_m**3 / (48 * bridge.flexural_rigidity_N_m2)
    assert abs(deflection / exact - 1) < tolerance


def _moving_force_midspan(bridge, mass, speed, t, n_modes=60):
    """Paper eqs. 15-19 with zero initial conditions, summed over modes (eq. 7).

    The transient constant N is derived here from Y(0) = dY/dt(0) = 0 with eq. 15; the printed
    eq. 20 swaps xi and beta in its numerator. The damping ratio of mode j is the Rayleigh one
    (equal to xi in modes 1 and 2), as in the FE model.
    """
    L, ei, mbar, xi0 = (bridge.span_m, bridge.flexural_rigidity_N_m2, bridge.mass_per_length_kg_m,
                        bridge.damping_ratio)
    w = (np.arange(1, n_modes + 1) * math.pi / L) ** 2 * math.sqrt(ei / mbar)       # eq. 13
    a_r = 2 * xi0 * w[0] * w[1] / (w[0] + w[1])
    b_r = 2 * xi0 / (w[0] + w[1])
    u = np.zeros_like(t)
    for j in range(1, n_modes + 1):
        wj = w[j - 1]
        xi = 0.5 * (a_r / wj + b_r * wj)
        if xi >= 1:
            continue                                 # overdamped high modes: negligible here
        wd = wj * math.sqrt(1 - xi**2)                                              # eq. 16
        delta = -2 * mass * GRAVITY * L**3 / (j**4 * math.pi**4 * ei)               # eq. 17
        beta = j * math.pi * speed / (L * wj)                                        # eq. 18
        den = (1 - beta**2) ** 2 + (2 * xi * beta) ** 2
        big_m = 2 * xi * beta * delta / den                                          # eq. 19
        p = delta * (1 - beta**2) / den
        big_n = (xi * wj * big_m - p * beta * wj) / wd
        om = j * math.pi * speed / L
        y = (np.exp(-xi * wj * t) * (big_m * np.cos(wd * t) + big_n * np.sin(wd * t))
             + delta / den * ((1 - beta**2) * np.sin(om * t) - 2 * xi * beta * np.cos(om * t)))
        u += y * math.sin(j * math.pi / 2)
    return u


@pytest.mark.parametrize("speed", [10.0, 30.0])
def test_moving_constant_force_against_closed_form(speed):
    sc = Scenario(physics=Physics(interaction=False), passes=(Pass(speed, 0.0),),
                  approach_length_m=0.0, departure_length_m=0.0)
    rec = engines.get("reference").simulate(sc, 0)
    on = (rec.x > 0) & (rec.x < sc.bridge.span_m)
    exact = _moving_force_midspan(sc.bridge, sc.vehicle.mass_kg, speed, rec.t[on])
    assert rel_rms(rec.truth["midspan_disp"][on], exact) < 2e-3
    # the wheel's contact force (eq. 6) still follows the body; the bridge feels only -m g
    m = sc.vehicle.mass_kg
    assert np.allclose(rec.truth["contact_force"], -m * GRAVITY - m * rec.acc)


def test_sprung_mass_on_rigid_harmonic_road_steady_state():
    amp, n = 0.005, 0.5                               # 5 mm at 2 m wavelength
    rough = Roughness.from_harmonics([n], [amp], [0.3])
    veh = Vehicle()
    speed = 10.0
    sc = Scenario(roughness=rough, passes=(Pass(speed, 0.0),), approach_length_m=60.0)
    rec = engines.get("reference").simulate(sc, 0)
    m, k, c = veh.mass_kg, veh.stiffness_N_m, veh.damping_N_s_m
    om = 2 * math.pi * n * speed
    h = (k + 1j * c * om) / (k - m * om**2 + 1j * c * om)
    steady = (rec.x > -30.0) & (rec.x < 0.0)          # transients decayed by exp(-7), off the bridge
    wz = amp * np.exp(1j * (2 * math.pi * n * rec.x[steady] + 0.3))
    acc_exact = (-(om**2) * h * wz).real
    assert rel_rms(rec.acc[steady], acc_exact) < 1e-4
    assert np.allclose(rec.truth["contact_disp"][steady], rough.height(rec.x[steady]))


def test_newmark_converged_to_1e4_against_ten_times_smaller_step():
    sc = scenarios.paper("C", seed=1)
    base = ReferenceEngine().simulate(sc, 0)
    fine = ReferenceEngine(substeps=10).simulate(sc, 0)
    assert rel_rms(base.acc, fine.acc) < 1e-4
    assert rel_rms(base.truth["midspan_disp"], fine.truth["midspan_disp"]) < 1e-4


def test_unilateral_contact_lifts_off_and_flies_freely():
    rough = Roughness.iso8608("E", seed=3)           # very poor road: the wheel hops now and then
    sc = Scenario(roughness=rough, passes=(Pass(10.0, 0.0),))
    bil = engines.get("reference").simulate(sc, 0)
    assert bil.truth["contact_force"].max() > 0.0      # the bilateral wheel would be pulled
    uni = engines.get("reference").simulate(
        dataclasses.replace(sc, physics=Physics(contact="unilateral")), 0)
    flying = uni.truth["lift_off"] > 0
    assert 0.0 < flying.mean() < 0.5
    assert uni.truth["contact_force"].max() <= 0.0     # a unilateral contact never pulls
    assert np.allclose(uni.acc[flying], -GRAVITY)      # the body falls freely while airborne
    assert np.allclose(uni.truth["contact_force"][flying], 0.0)


def test_moving_force_bridge_still_reports_lift_off():
    sc = Scenario(roughness=Roughness.iso8608("E", seed=3), passes=(Pass(10.0, 0.0),),
                  physics=Physics(interaction=False, contact="unilateral"))
    rec = engines.get("reference").simulate(sc, 0)
    assert rec.truth["lift_off"].mean() > 0.01
    assert rec.truth["contact_force"].max() <= 0.0


def test_interaction_off_bridge_response_is_proportional_to_mass():
    sc = dataclasses.replace(scenarios.paper("C", seed=1), physics=Physics(interaction=False))
    r1 = engines.get("reference").simulate(sc, 0)
    r2 = engines.get("reference").simulate(sc, 1)
    lam = sc.added_mass_ratio(1)
    assert rel_rms(r2.truth["midspan_disp"], lam * r1.truth["midspan_disp"]) < 1e-12


def test_record_channels_and_metadata():
    sc = scenarios.paper("A", seed=2)
    rec = engines.get("reference").simulate(sc, 1)
    n = rec.t.size
    assert np.allclose(np.diff(rec.t), 1e-3)
    assert np.allclose(rec.x, -20.0 + 10.0 * rec.t)
    for key in engines.TRUTH_CHANNELS:
        assert rec.truth[key].shape == (n,)
    assert rec.truth["beam_disp"].shape == (rec.truth["beam_t"].size, sc.bridge.n_elements + 1)
    assert rec.meta["vehicle_mass_kg"] == 1100.0
    assert rec.meta["engine"] == "reference" and rec.meta["wall_time_s"] > 0
    # the wheel follows the deck: w = u_b + R (bilateral contact)
    assert np.allclose(rec.truth["contact_disp"], rec.truth["bridge_disp"] + sc.roughness.height(rec.x))
    # paper eq. 6: F = -m g + k (u_v - w) + c (du_v - dw); here through the body's equation
    m = rec.meta["vehicle_mass_kg"]
    assert np.allclose(rec.truth["contact_force"], -m * GRAVITY - m * rec.acc)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_record_check_names_the_first_channel_and_time_that_is_not_finite(bad):
    rec = engines.get("reference").simulate(scenarios.paper("A", seed=2), 0)
    assert rec.check() is rec
    huge = dataclasses.replace(rec, truth=dict(rec.truth, vehicle_disp=np.full(rec.t.size, 1.7e308)))
    assert huge.check() is huge                        # large but finite is not an error
    broken = dict(rec.truth, contact_force=rec.truth["contact_force"].copy())
    broken["contact_force"][1234] = bad
    with pytest.raises(engines.EngineError, match=r"channel contact_force is not finite from "
                                                  rf"t = {rec.t[1234]:.4f} s"):
        dataclasses.replace(rec, truth=broken).check()
    short = dict(rec.truth, midspan_disp=rec.truth["midspan_disp"][:-1])
    with pytest.raises(engines.EngineError, match=r"channel midspan_disp has shape"):
        dataclasses.replace(rec, truth=short).check()


def test_unknown_engine_and_bad_pass_index():
    with pytest.raises(ValueError, match="engine must be one of"):
        engines.get("nope")
    with pytest.raises(ValueError, match="pass_index"):
        engines.get("reference").simulate(scenarios.paper("A"), 5)
    assert "reference" in engines.available()


def test_compiled_march_equals_a_plain_nodal_newmark_solve():
    """The compiled modal march (engines/reference_kernel.py) against Newmark's average
    acceleration written out on the monolithic nodal system (bridge FE DOFs and the sprung mass,
    the wheel's coupling rebuilt every step from its Hermite shape functions, the exact
    kinematics w' = N q' + v N' q + v R'): the modal form is an exact change of variables, so
    the two agree to rounding."""
    from engines.reference import hermite_shape
    sc = dataclasses.replace(scenarios.paper("C", seed=2), approach_length_m=2.0,
                             departure_length_m=1.0,
                             bridge=dataclasses.replace(scenarios.paper("C").bridge, n_elements=6))
    eng = ReferenceEngine(extrapolate=False)
    rec = eng.simulate(sc, 0)
    beam = eng.model(sc.bridge)
    veh, ps = sc.vehicle, sc.passes[0]
    m, k, c, v = veh.mass_kg + ps.added_mass_kg, veh.stiffness_N_m, veh.damping_N_s_m, ps.speed_m_s
    nb = beam.free_dofs.size
    M = np.zeros((nb + 1, nb + 1))
    M[:nb, :nb], M[nb, nb] = beam.mass, m
    Kb = beam.stiffness
    Cb = beam.rayleigh_alpha * beam.mass + beam.rayleigh_beta * Kb
    h = 1.0 / sc.sensor.sampling_rate_hz
    t = rec.t
    x = -sc.approach_length_m + v * t
    R, Rp = sc.roughness.height(x), sc.roughness.slope(x)

    def shapes(xx):                      # N(x), N'(x) on the free DOFs (zero off the deck)
        n_full, dn_full = np.zeros(2 * (beam.n_elements + 1)), np.zeros(2 * (beam.n_elements + 1))
        if 0.0 <= xx <= beam.span:
            nodes = beam.node_x
            e = min(int(np.searchsorted(nodes, xx, side="right")) - 1, beam.n_elements - 1)
            le = nodes[e + 1] - nodes[e]
            n, dn = hermite_shape(np.array([(xx - nodes[e]) / le]), le)
            n_full[2 * e:2 * e + 4], dn_full[2 * e:2 * e + 4] = n[0], dn[0]
        return n_full[beam.free_dofs], dn_full[beam.free_dofs]

    def system(i):                       # C(t), K(t) and the load of the coupled system at t_i
        N, dN = shapes(x[i])
        a = np.append(-N, 1.0)           # f = k (a.z - R) + c (a.z' - v N'.q - v R')
        K = np.zeros((nb + 1, nb + 1))
        C = np.zeros((nb + 1, nb + 1))
        K[:nb, :nb], C[:nb, :nb] = Kb, Cb
        conv = np.append(-v * dN, 0.0)
        K += np.outer(a, k * a + c * conv)      # vehicle: +f; bridge: -N f (F = -W + f on it)
        C += c * np.outer(a, a)
        load = np.append(-N * m * GRAVITY, 0.0) + a * (k * R[i] + c * v * Rp[i])
        return C, K, load

    z = np.zeros(nb + 1)
    z[nb] = R[0]                         # static equilibrium over R(x0), at rest
    zd = np.zeros(nb + 1)
    C, K, load = system(0)
    zdd = np.linalg.solve(M, load - C @ zd - K @ z)
    acc = [zdd[nb]]
    for i in range(1, t.size):
        C, K, load = system(i)
        zt, zdt = z + h * zd + h * h / 4 * zdd, zd + h / 2 * zdd
        zdd = np.linalg.solve(M + h / 2 * C + h * h / 4 * K, load - C @ zdt - K @ zt)
        z, zd = zt + h * h / 4 * zdd, zdt + h / 2 * zdd
        acc.append(zdd[nb])
    assert np.max(np.abs(rec.acc - np.array(acc))) < 1e-9 * np.max(np.abs(rec.acc))


def test_richardson_record_is_the_combination_of_the_two_plain_runs():
    """The extrapolated record is (4 y_{h/2} - y_h) / 3 of the plain runs at h/2 and h in every
    channel and truth series (the engine combines the states before it builds the record, so
    this checks that nothing derived from them, e.g. a sensor or the beam's displacement, is left
    out of the combination), on a two-axle vehicle with four accelerometers. To 1e-10 of each
    series' peak: the plain run at h evaluates the road on its own grid (chirp-z, rounding
    ~1e-12 relative) where the extrapolation takes every other point of the h/2 grid; the
    extrapolation's own correction is 1e-3 of the peak."""
    from scenarios.vehicles import preset
    base = scenarios.paper("C", seed=3)
    sc = dataclasses.replace(base, vehicle=preset("vbi2d-two-axle"), approach_length_m=3.0,
                             departure_length_m=1.0)
    ext = ReferenceEngine().simulate(sc, 1)
    fine = ReferenceEngine(substeps=2, extrapolate=False).simulate(sc, 1)
    coarse = ReferenceEngine(substeps=1, extrapolate=False).simulate(sc, 1)
    assert ext.meta["extrapolated"] is True and ext.meta["solver_step_s"] == coarse.meta["solver_step_s"]
    assert len(ext.channels) >= 2
    for name, val in ext.channels.items():
        want = (4.0 * fine.channels[name] - coarse.channels[name]) / 3.0
        assert np.allclose(val, want, rtol=0, atol=1e-10 * np.abs(want).max()), name
    for key, val in ext.truth.items():
        if key in ("beam_x", "beam_t") or key.startswith("lift_off") or key.startswith("contact_x"):
            assert np.array_equal(val, fine.truth[key]), key
            continue
        want = (4.0 * fine.truth[key] - coarse.truth[key]) / 3.0
        assert np.allclose(val, want, rtol=0, atol=1e-10 * max(np.abs(want).max(), 1e-300)), key
    # and it differs from the fine run by an O(h^2) correction, not by nothing
    assert not np.allclose(ext.acc, fine.acc, rtol=0, atol=1e-5 * np.abs(fine.acc).max())


def test_runs_over_other_profiles_share_the_grid_and_vehicle_step_and_give_each_own_record():
    """The engine keeps the road-independent part of its step grid and the vehicle's step
    matrices between passes (a sweep's runs over other profiles and masses): a pass simulated
    after others on the same grid equals, to the last bit, the same pass simulated by a fresh
    engine, and a profile's record is not another's (the road is per profile)."""
    cases = [scenarios.paper("C", seed=s) for s in (1, 2, 3)]
    shared = ReferenceEngine()
    recs = [[shared.simulate(sc, i) for i in range(2)] for sc in cases]
    assert len(shared._geometries) == 1                       # one grid key for all of them
    for sc, got in zip(cases, recs):
        for i, rec in enumerate(got):
            want = ReferenceEngine().simulate(sc, i)
            for key in ("acc", "x"):
                assert np.array_equal(getattr(rec, key), getattr(want, key)), key
            for key, val in want.truth.items():
                assert np.array_equal(rec.truth[key], val), key
    assert not np.allclose(recs[0][0].acc, recs[1][0].acc)
    # the records own their channels: writing into one leaves the engine's grid and the next
    # pass alone
    recs[0][0].truth["contact_x/wheel"][:] = 0.0
    again = shared.simulate(cases[0], 0)
    assert np.array_equal(again.x, ReferenceEngine().simulate(cases[0], 0).x)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_the_kernels_small_solve_equals_numpy(n):
    """The contact-force solve of the compiled march (closed form for one and two contacts,
    pivoted elimination beyond) against numpy's LU, on random systems and on one whose first
    pivot is zero."""
    from engines.reference_kernel import _solve_small
    rng = np.random.default_rng(n)
    systems = [np.eye(n) + 0.3 * rng.standard_normal((n, n)) for _ in range(20)]
    if n > 1:
        systems.append(np.roll(np.eye(n), 1, axis=1) + np.diag(np.r_[0.0, np.full(n - 1, 0.5)]))
    for lhs in systems:
        rhs = rng.standard_normal(n)
        out = np.empty(n)
        _solve_small(lhs.copy(), rhs.copy(), out)
        ref = np.linalg.solve(lhs, rhs)
        assert np.max(np.abs(out - ref)) <= 1e-12 * np.max(np.abs(ref)) * np.linalg.cond(lhs)
