"""Vehicle models (scenarios.vehicles) and the reference engine's multi-DOF, multi-contact coupling
against closed-form theory: natural frequencies, harmonic steady states, wheelbase filtering, the
sprung-mass limit of the quarter car, static loads and the static deflection they cause."""

import dataclasses
import math

import numpy as np
import pytest

import engines
import scenarios
from engines.reference import BeamModel
from scenarios import LinearVehicle, QuarterCar, Roughness, SprungMass, TwoAxle
from scenarios.report import rel_rms
from scenarios.vehicles import PRESETS, preset, vehicle_from_dict, vehicle_to_dict

G = engines.GRAVITY


def _quarter_car_frequencies_hz(ms, mu, ks, kt):
    """The closed-form 2-DOF frequencies: ms mu w^4 - (ms (ks + kt) + mu ks) w^2 + ks kt = 0."""
    a, b, c = ms * mu, -(ms * (ks + kt) + mu * ks), ks * kt
    disc = math.sqrt(b * b - 4 * a * c)
    return sorted(math.sqrt((-b + s * disc) / (2 * a)) / (2 * math.pi) for s in (-1, 1))


def test_every_preset_builds_and_cites_a_source():
    for name, (factory, source) in PRESETS.items():
        vehicle = preset(name)
        system = vehicle.system()
        assert system.n_dof >= 1 and len(source) > 20
        assert vehicle_from_dict(vehicle_to_dict(vehicle)) == vehicle          # files round-trip
    with pytest.raises(ValueError, match="preset must be one of"):
        preset("tricycle")


def test_sprung_mass_frequency():
    v = SprungMass(1000.0, 5e4, 5000.0)
    (f,) = v.system().natural_frequencies_hz()
    assert f == pytest.approx(math.sqrt(5e4 / 1000.0) / (2 * math.pi), rel=1e-12)


@pytest.mark.parametrize("name", ["golden-car", "vbi2d-quarter-car"])
def test_quarter_car_frequencies_closed_form(name):
    qc = preset(name)
    got = qc.system().natural_frequencies_hz()
    want = _quarter_car_frequencies_hz(qc.body_mass_kg, qc.axle_mass_kg,
                                       qc.suspension_stiffness_N_m, qc.tyre_stiffness_N_m)
    np.testing.assert_allclose(got, want, rtol=1e-10)
    if name == "golden-car":                     # Sayers' Golden Car: 1.21 Hz and 11.0 Hz
        np.testing.assert_allclose(got, [1.208, 11.00], rtol=2e-3)


@pytest.mark.parametrize("name", ["vbi2d-two-axle", "vbi2d-two-axle-template"])
def test_symmetric_two_axle_decouples_into_two_quarter_cars(name):
    # a symmetric vehicle: heave (axles in phase) is a quarter car of half the body on one
    # suspension; pitch (axles in antiphase) one of I / (2 a^2) (the coordinate a theta)
    v = preset(name)
    a = v.front_axle_to_cg_m
    assert a == v.rear_axle_to_cg_m
    ks, kt, mu = v.front_suspension_stiffness_N_m, v.front_tyre_stiffness_N_m, v.front_axle_mass_kg
    heave = _quarter_car_frequencies_hz(v.body_mass_kg / 2, mu, ks, kt)
    pitch = _quarter_car_frequencies_hz(v.pitch_inertia_kg_m2 / (2 * a * a), mu, ks, kt)
    np.testing.assert_allclose(v.system().natural_frequencies_hz(), sorted(heave + pitch), rtol=1e-9)


def test_static_loads_follow_the_lever_rule():
    v = TwoAxle(body_mass_kg=9000.0, pitch_inertia_kg_m2=30000.0, front_axle_to_cg_m=1.5,
                rear_axle_to_cg_m=3.0, front_axle_mass_kg=600.0, rear_axle_mass_kg=900.0)
    W = v.system().static_loads(G)
    body = 9000.0 * G
    assert W[0] == pytest.approx(body * 3.0 / 4.5 + 600.0 * G, rel=1e-12)
    assert W[1] == pytest.approx(body * 1.5 / 4.5 + 900.0 * G, rel=1e-12)
    qc = QuarterCar()
    assert qc.system().static_loads(G)[0] == pytest.approx(qc.total_mass_kg * G, rel=1e-12)
    # an added mass (at the centre of gravity) loads the axles by the same rule
    W2 = v.system().with_added_mass(450.0).static_loads(G)
    np.testing.assert_allclose(W2 - W, [450.0 * G * 3.0 / 4.5, 450.0 * G * 1.5 / 4.5], rtol=1e-12)


def test_bad_vehicles_are_refused_with_the_field_named():
    with pytest.raises(ValueError, match=r"QuarterCar.axle_mass_kg must be a finite number in \[0.1, 1e\+07\] kg; got 0.0"):
        QuarterCar(axle_mass_kg=0.0)
    with pytest.raises(ValueError, match="sensor_offset_m"):
        TwoAxle(sensor_offset_m=5.0)
    with pytest.raises(ValueError, match="unknown keys"):
        vehicle_from_dict({"model": "quarter_car", "body_mas_kg": 1.0})
    with pytest.raises(ValueError, match="model must be one of"):
        vehicle_from_dict({"model": "hovercraft"})
    with pytest.raises(ValueError, match="2 x 2"):
        LinearVehicle(dof_names=["a", "b"], mass=[[1, 0]], stiffness=[[1, 0], [0, 1]],
                      damping=[[0, 0], [0, 0]],
                      contacts=[{"name": "w", "dof": "b", "offset_m": 0.0, "stiffness_N_m": 1.0}])
    with pytest.raises(ValueError, match="no static equilibrium"):
        LinearVehicle(dof_names=["a", "b"], mass=[[1, 0], [0, 1]], stiffness=[[0, 0], [0, 0]],
                      damping=[[0, 0], [0, 0]],
                      contacts=[{"name": "w", "dof": "b", "offset_m": 0.0, "stiffness_N_m": 1.0}])


def test_linear_vehicle_from_toml_equals_the_quarter_car():
    # VBI-2D's way of defining a vehicle: DOFs, M, C, K and the tyres' DOFs
    qc = preset("vbi2d-quarter-car")
    ks, cs = qc.suspension_stiffness_N_m, qc.suspension_damping_N_s_m
    lin = vehicle_from_dict({
        "model": "linear", "dof_names": ["body", "axle"],
        "mass": [[qc.body_mass_kg, 0.0], [0.0, qc.axle_mass_kg]],
        "stiffness": [[ks, -ks], [-ks, ks]], "damping": [[cs, -cs], [-cs, cs]],
        "contacts": [{"name": "tyre", "dof": "axle", "offset_m": 0.0,
                      "stiffness_N_m": qc.tyre_stiffness_N_m, "damping_N_s_m": qc.tyre_damping_N_s_m}]})
    np.testing.assert_allclose(lin.system().natural_frequencies_hz(),
                               qc.system().natural_frequencies_hz(), rtol=1e-12)
    sc = dataclasses.replace(_rigid_road_scenario(0.2), vehicle=lin, approach_length_m=5.0)
    sq = dataclasses.replace(sc, vehicle=qc)
    eng = engines.get("reference")
    a, b = eng.simulate(sc, 0), eng.simulate(sq, 0)
    np.testing.assert_allclose(a.channels["axle"], b.channels["axle"], rtol=0, atol=1e-12 * np.abs(b.channels["axle"]).max())
    assert vehicle_from_dict(vehicle_to_dict(lin)) == lin


# ------------------------------------------------------------------ on a rigid road
def _rigid_road_scenario(wavelength_m, amplitude_m=1e-3, approach_m=60.0, speed=10.0):
    """A single harmonic R(x) = a cos(2 pi x / lambda) on a long rigid approach (the records
    before the bridge are a vehicle on a rigid road)."""
    rough = Roughness.from_harmonics([1.0 / wavelength_m], [amplitude_m], [0.3])
    return scenarios.Scenario(roughness=rough, approach_length_m=approach_m,
                              passes=(scenarios.Pass(speed, 0.0),), name="rigid-road")


def _steady_amplitude(t, y, omega, window):
    """Complex amplitude Y of y = Re(Y exp(i omega t)) by least squares over ``window``."""
    tt, yy = t[window], y[window]
    basis = np.column_stack([np.cos(omega * tt), -np.sin(omega * tt), np.ones_like(tt)])
    c, *_ = np.linalg.lstsq(basis, yy, rcond=None)
    return c[0] + 1j * c[1]


def _quarter_car_response(qc, omega):
    """Body and axle displacement per unit road displacement, by hand (no VehicleSystem)."""
    ms, mu = qc.body_mass_kg, qc.axle_mass_kg
    ks, cs, kt, ct = (qc.suspension_stiffness_N_m, qc.suspension_damping_N_s_m,
                      qc.tyre_stiffness_N_m, qc.tyre_damping_N_s_m)
    zs, zt = ks + 1j * omega * cs, kt + 1j * omega * ct
    A = np.array([[zs - ms * omega**2, -zs], [-zs, zs + zt - mu * omega**2]])
    return np.linalg.solve(A, [0.0, zt])


@pytest.mark.parametrize("name, wavelength, approach", [("golden-car", 1.3, 60.0), ("golden-car", 7.0, 60.0),
                                                        ("vbi2d-quarter-car", 2.0, 400.0)])
def test_quarter_car_harmonic_steady_state(name, wavelength, approach):
    # (the VBI-2D body has 5 % damping: its start-up transient needs 40 s to fade below 1e-5)
    qc = preset(name)
    sc = dataclasses.replace(_rigid_road_scenario(wavelength, approach_m=approach), vehicle=qc)
    rec = engines.get("reference").simulate(sc, 0)
    omega = 2 * math.pi * 10.0 / wavelength
    window = (rec.x > -25.0) & (rec.x < -1.0)              # transients gone, not yet on the bridge
    Rhat = _steady_amplitude(rec.t, rec.truth["contact_disp"], omega, window)
    want = _quarter_car_response(qc, omega) * Rhat
    for dof, w_ in zip(("body", "axle"), want):
        got = _steady_amplitude(rec.t, rec.truth[f"dof_disp/{dof}"], omega, window)
        assert abs(got - w_) <= 2e-4 * abs(w_) + 1e-12, (dof, got, w_)
        acc = _steady_amplitude(rec.t, rec.channels[dof], omega, window)
        assert abs(acc + omega**2 * w_) <= 2e-4 * abs(omega**2 * w_), dof


def test_symmetric_two_axle_wheelbase_filtering():
    # wavelength = spacing: both axles see the same road at once, pitch is not excited;
    # wavelength = twice the spacing: they see opposite roads, heave is not excited
    v = preset("vbi2d-two-axle-template")
    spacing = v.axle_spacing_m
    eng = engines.get("reference")
    amp = {}
    for wavelength in (spacing, 2 * spacing, 1.37 * spacing):
        sc = dataclasses.replace(_rigid_road_scenario(wavelength), vehicle=v)
        rec = eng.simulate(sc, 0)
        omega = 2 * math.pi * 10.0 / wavelength
        window = (rec.x > -25.0) & (rec.x < -1.0)
        amp[wavelength] = {d: abs(_steady_amplitude(rec.t, rec.truth[f"dof_disp/{d}"], omega, window))
                           for d in ("body", "pitch")}
    generic = amp[1.37 * spacing]
    assert generic["body"] > 1e-5 and generic["pitch"] > 1e-6           # both excited in general
    assert amp[spacing]["pitch"] < 1e-5 * generic["pitch"]
    assert amp[2 * spacing]["body"] < 1e-5 * generic["body"]


def test_quarter_car_tends_to_the_sprung_mass():
    # a light axle on a stiff tyre: the quarter car's body moves as the paper's sprung mass on
    # the same suspension; the difference is first order in m_u / m_s and k_s / k_t. Compared on
    # the bridge: at t = 0 the sprung mass's massless wheel already moves with the road (v R')
    # while the axle starts at rest, a start-up transient that differs by convention
    sc = scenarios.paper("C", seed=1)
    eng = engines.get("reference")
    sm = eng.simulate(sc, 1)
    on = (sm.x >= 0.0) & (sm.x <= sc.bridge.span_m)
    diffs = []
    for scale in (1.0, 0.5):
        qc = QuarterCar(1000.0, 1.0 * scale, 5e4, 5000.0, 4e8 / scale, 0.0)
        rec = eng.simulate(dataclasses.replace(sc, vehicle=qc), 1)
        diffs.append(rel_rms(rec.acc[on], sm.acc[on]))
        assert rel_rms(rec.truth["midspan_disp"], sm.truth["midspan_disp"]) < 1e-3 * scale
    assert diffs[0] < 5e-3                   # measured 4.3e-3 (m_u = 1 kg, k_t = 4e8 N/m)
    assert 0.45 < diffs[1] / diffs[0] < 0.55  # halves with the small parameters (0.499)


def test_quarter_car_on_the_bridge_conserves_the_weight():
    # the tyre's mean force over the pass is the vehicle's weight (no net vertical motion)
    sc = dataclasses.replace(scenarios.paper("A", seed=2), vehicle=preset("golden-car"))
    rec = engines.get("reference").simulate(sc, 1)
    m = sc.vehicle_mass_kg(1)
    assert np.mean(rec.truth["contact_force"]) == pytest.approx(-m * G, rel=2e-3)


# ------------------------------------------------------------------ static deflection
def _static_midspan(loads, positions, span, ei):
    """u(L/2) of a simply supported beam under point loads P at a (superposition, downward P)."""
    x = span / 2
    out = 0.0
    for p, a in zip(loads, positions):
        b = span - a
        if a <= x:     # load left of x: u = P a (L - x) (2 L x - x^2 - a^2) / (6 L EI)
            out += p * a * (span - x) * (2 * span * x - x * x - a * a) / (6 * span * ei)
        else:
            out += p * b * x * (span * span - b * b - x * x) / (6 * span * ei)
    return -out


def test_two_axle_standing_on_the_bridge_deflects_it_by_superposition():
    v = preset("vbi2d-two-axle")
    W = v.system().static_loads(G)
    bridge = scenarios.Bridge(n_elements=50)                # nodes every 0.5 m
    beam = BeamModel(bridge)
    front = 15.0
    positions = (front, front - v.axle_spacing_m)           # both at nodes
    F = np.zeros(beam.free_dofs.size)
    for load, xk in zip(W, positions):
        phi, _ = beam.shapes_at(np.array([xk]))
        F = F - load * phi[0]                               # modal load (downward)
    q = F / beam.omega**2                                   # static modal displacements
    mid, _ = beam.shapes_at(np.array([12.5]))
    want = _static_midspan(W, positions, bridge.span_m, bridge.flexural_rigidity_N_m2)
    # Hermite elements are nodally exact; the modal sum rounds at cond(K) eps ~ 1e-8
    assert float(mid[0] @ q) == pytest.approx(want, rel=1e-7)

    # the same on the engine, crawling: the midspan deflection when the axles are there
    sc = scenarios.Scenario(bridge=bridge, vehicle=v, roughness=Roughness.smooth(),
                            passes=(scenarios.Pass(0.5, 0.0),), approach_length_m=2.0,
                            departure_length_m=1.0, sensor=scenarios.Sensor(sampling_rate_hz=50.0))
    rec = engines.get("reference").simulate(sc, 0)
    at = int(np.argmin(np.abs(rec.x - front)))
    assert rec.truth["midspan_disp"][at] == pytest.approx(want, rel=1e-2)   # quasi-static


# ------------------------------------------------------------------ contact profiles (estimator)
def _detrended(v, keep):
    v = np.asarray(v, dtype=float)[keep]
    t = np.arange(v.size)
    return v - np.polyval(np.polyfit(t, v, 1), t)


@pytest.mark.parametrize("name", ["paper", "golden-car", "vbi2d-quarter-car", "vbi2d-two-axle"])
def test_contact_displacements_recover_every_contact_from_all_channels(name):
    # the vehicle's equations inverted from its accelerometers alone (estimator.contact_point):
    # every contact's w_k equals the engine's truth to the integration rule's accuracy, up to the
    # unknown initial state's offset, trend and tyre-damper transient (the record starts at
    # rest, so it is small: compared after 2 s, when the transient has decayed)
    from estimator.contact_point import contact_displacements
    from estimator.robust import wheel_profile
    from estimator.vehicle_model import LinearModel
    sc = dataclasses.replace(scenarios.paper("C", seed=1), vehicle=preset(name))
    rec = engines.get("reference").simulate(sc, 1)
    model = LinearModel.from_vehicle(engines.Problem.from_scenario(sc, 1).vehicle)
    w = contact_displacements(model, rec.channels, 1000.0)
    keep = rec.t > 2.0
    for k, c in enumerate(rec.contact_names):
        got, want = _detrended(w[:, k], keep), _detrended(rec.truth[f"contact_disp/{c}"], keep)
        assert rel_rms(got, want) < 2e-3, (c, rel_rms(got, want))
    if name == "paper":          # the sprung mass: the robust estimator's wheel profile itself
        # (the same equations in another order: they differ by the integrals' rounding, 2e-11 m)
        m, k, c = sc.vehicle.sprung_mass_equivalent()
        np.testing.assert_allclose(w[:, 0], wheel_profile(rec.acc, 1000.0, m + 100.0, k, c),
                                   rtol=0, atol=1e-9)


def test_the_crosscheck_linear_form_of_the_two_axle_vehicle_is_the_same_vehicle():
    # vbi crosscheck checks the general linear model through the VBI-2D truck written as M, C,
    # K and tyres on DOFs: the reference engine must give the TwoAxle model's records
    from scenarios.commands.crosscheck import as_linear_vehicle, scenarios_to_check
    truck = preset("vbi2d-two-axle")
    lin = as_linear_vehicle(truck)
    assert lin.model == "linear"
    np.testing.assert_allclose(lin.system().natural_frequencies_hz(),
                               truck.system().natural_frequencies_hz(), rtol=1e-12)
    sc = dataclasses.replace(scenarios.paper("C", seed=1), vehicle=truck, approach_length_m=5.0)
    eng = engines.get("reference")
    a = eng.simulate(dataclasses.replace(sc, vehicle=lin), 0)
    b = eng.simulate(sc, 0)
    for name in b.channels:
        np.testing.assert_allclose(a.channels[name], b.channels[name], rtol=0,
                                   atol=1e-12 * np.abs(b.channels[name]).max())
    assert "linear-two-axle-C" in scenarios_to_check("C")
