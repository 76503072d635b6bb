"""Passes that the estimators' model does not describe exactly, made with the suite's engines.

An independent simulator's passes, or a real vehicle's, differ from what an estimator is told in
ways the suite's own records never do (issue 16). :class:`Mismatch` names the differences and
:func:`make_passes` makes the passes with them:

* ``timing_offset_samples``: the acceleration record lags the vehicle's motion by this fraction
  of a sample (a sensor's anti-alias filter, an acquisition delay): the reading at t_k is
  a(t_k - tau), by local 8-point Lagrange interpolation of the engine's record;
* ``slope``: ``"linear-backward"`` hands the engine the profile the way a simulator does that
  interpolates it linearly and takes its rate as a backward difference over its step
  (``scenarios.roughness``, spacing v / fs): the damper's input c w' then lags by half a sample;
* ``stiffness_error``, ``damping_error``: the vehicle that made the passes has k (1 + e) and
  c (1 + e) where the estimator is told k and c;
* ``added_mass_error``: the added masses were (1 + e) times what the estimator is told;
* ``jump_start``: the profile starts flat at the record's first sample and is blended in over
  ``ONSET_LENGTH_M``, so the record starts with a step the sampling does not resolve (0, then
  about c v R'(x0) / m); the engine steps at ``JUMP_SOLVER_STEP_S`` to resolve it;
* ``noise_percent_rms``: white sensor noise (``scenarios.Sensor``).

:func:`estimate` runs either estimator on such passes with what a user would state (the nominal
vehicle, the nominal masses, and optionally the timing) and scores it against the truth.
Everything is built from the public engine interface; no engine is changed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["Mismatch", "PassSet", "make_passes", "estimate", "score", "delay_record",
           "delay_channels", "perturbed_vehicle", "true_scenario",
           "ONSET_LENGTH_M", "JUMP_SOLVER_STEP_S", "TARGET_CASES"]

#: Length [m] over which the profile is blended in when the record starts with a jump: 1 cm,
#: one sample at the paper's 10 m/s and 1 kHz, so the step is not resolved by the record.
ONSET_LENGTH_M = 0.01
#: Engine step [s] for passes that start with a jump: fine enough to resolve the 1 cm onset (the
#: default 1 ms step moves the first samples' velocity by 2e-5 m/s; 0.2 ms agrees with 0.1 ms to
#: 5e-8 m/s).
JUMP_SOLVER_STEP_S = 2e-4


@dataclasses.dataclass(frozen=True)
class Mismatch:
    """The differences between the passes and the model an estimator is told (module docstring).

    Errors are fractions (0.1 = the passes' vehicle has 10 % more than stated).
    """

    timing_offset_samples: float = 0.0
    slope: str = "analytic"
    stiffness_error: float = 0.0
    damping_error: float = 0.0
    added_mass_error: float = 0.0
    jump_start: bool = False
    noise_percent_rms: float = 0.0

    def __post_init__(self):
        from .roughness import REPRESENTATIONS
        if self.slope not in REPRESENTATIONS:
            raise ValueError(f"Mismatch.slope must be one of {REPRESENTATIONS}; got {self.slope!r}")
        for name in ("timing_offset_samples", "stiffness_error", "damping_error",
                     "added_mass_error", "noise_percent_rms"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"Mismatch.{name} must be a finite number; got {value!r}")
        for name in ("stiffness_error", "damping_error", "added_mass_error"):
            if not getattr(self, name) > -0.9:
                raise ValueError(f"Mismatch.{name} must be > -0.9; got {getattr(self, name)!r}")
        if self.noise_percent_rms < 0:
            raise ValueError(f"Mismatch.noise_percent_rms must be >= 0; got {self.noise_percent_rms!r}")

    def label(self) -> str:
        parts = []
        if self.timing_offset_samples:
            parts.append(f"delay {self.timing_offset_samples:+g} sample")
        if self.slope != "analytic":
            parts.append(self.slope)
        if self.stiffness_error or self.damping_error:
            parts.append(f"k {100 * self.stiffness_error:+g} %, c {100 * self.damping_error:+g} %")
        if self.added_mass_error:
            parts.append(f"added mass {100 * self.added_mass_error:+g} %")
        if self.jump_start:
            parts.append("jump start")
        if self.noise_percent_rms:
            parts.append(f"{self.noise_percent_rms:g} % noise")
        return ", ".join(parts) or "none"


#: The issue's target cases: each mismatch alone and all together (noise is added separately).
TARGET_CASES = {
    "half-sample delay (linear-backward slope)": Mismatch(slope="linear-backward"),
    "k and c +10 %": Mismatch(stiffness_error=0.1, damping_error=0.1),
    "added mass +2 %": Mismatch(added_mass_error=0.02),
    "record starts with a jump": Mismatch(jump_start=True),
    "all together": Mismatch(slope="linear-backward", stiffness_error=0.1, damping_error=0.1,
                             added_mass_error=0.02, jump_start=True),
}


@dataclasses.dataclass
class PassSet:
    """Passes made with a :class:`Mismatch` and what a user would state about them.

    Attributes
    ----------
    scenario : Scenario
        The scenario the passes were simulated from (its vehicle and masses are the true ones).
    records : list of engines.Record
        The passes as read (timing offset and noise applied; ``truth["acc_clean"]`` without).
    stated_vehicle : Vehicle
        m_v, k_v, c_v as the estimator is told them.
    stated_masses_kg : list of float
        The total mass of each pass as the estimator is told it.
    mismatch : Mismatch
    """

    scenario: object
    records: list
    stated_vehicle: object
    stated_masses_kg: list
    mismatch: Mismatch

    @property
    def true_roughness(self):
        return self.scenario.roughness


def delay_record(acc, sampling_rate_hz: float, delay_s: float) -> np.ndarray:
    """The record a(t_k - delay) from samples a(t_k), by local 8-point Lagrange interpolation
    (``estimator.interp``; relative error ~1e-5 at a fifth of the sampling rate). Before the
    first sample the stencil is one-sided (the record has no earlier samples)."""
    from estimator.interp import LagrangeInterpolator

    a = np.asarray(acc, dtype=float)
    if delay_s == 0:
        return a.copy()
    t = np.arange(a.size) / sampling_rate_hz
    at = np.clip(t - delay_s, t[0], t[-1])
    return LagrangeInterpolator(t, at, 8)(a)


def perturbed_vehicle(vehicle, stiffness_error: float = 0.0, damping_error: float = 0.0):
    """``vehicle`` with its suspension's stiffness times (1 + ``stiffness_error``) and damping
    times (1 + ``damping_error``): the sprung mass's own spring and dashpot, a quarter car's or a
    two-axle vehicle's suspensions (the tyres as they are). A ``LinearVehicle`` names no
    suspension: ``ValueError``."""
    if not (stiffness_error or damping_error):
        return vehicle
    changes = {}
    for f in dataclasses.fields(vehicle):
        for kind, error in (("stiffness_N_m", stiffness_error), ("damping_N_s_m", damping_error)):
            if f.name == kind or f.name.endswith("suspension_" + kind):
                changes[f.name] = getattr(vehicle, f.name) * (1 + error)
    if not changes:
        raise ValueError(f"a {vehicle.model} vehicle names no suspension to perturb")
    return dataclasses.replace(vehicle, **changes)


def true_scenario(scenario, mismatch: Mismatch):
    """The scenario whose passes carry ``mismatch``'s physical differences from ``scenario``
    (what the estimators are told): the profile's onset and representation, the suspension's
    errors (:func:`perturbed_vehicle`) and the added masses'. The timing offset acts on the
    records (:func:`delay_channels`) and the noise on the sensor, not here."""
    sc = scenario
    v = sc.passes[0].speed_m_s
    fs = sc.sensor.sampling_rate_hz
    rough = sc.roughness
    if mismatch.jump_start:
        rough = rough.with_onset(-sc.approach_length_m, ONSET_LENGTH_M)
    if mismatch.slope != "analytic":
        rough = rough.represented(mismatch.slope, v / fs)
    vehicle = perturbed_vehicle(sc.vehicle, mismatch.stiffness_error, mismatch.damping_error)
    passes = tuple(dataclasses.replace(p, added_mass_kg=p.added_mass_kg * (1 + mismatch.added_mass_error))
                   for p in sc.passes)
    true_sc = dataclasses.replace(sc, roughness=rough, vehicle=vehicle, passes=passes)
    if mismatch.jump_start:
        true_sc = dataclasses.replace(true_sc, solver_step_s=min(JUMP_SOLVER_STEP_S, 1.0 / fs))
    return true_sc


def delay_channels(record, sampling_rate_hz: float, delay_s: float):
    """A copy of an engine ``Record`` whose every accelerometer channel (``channels`` and
    ``acc``) reads ``delay_s`` late (:func:`delay_record`); positions and truth as they were."""
    if not delay_s:
        return record
    channels = {k: delay_record(v, sampling_rate_hz, delay_s) for k, v in record.channels.items()}
    primary = record.meta.get("primary_sensor")
    acc = channels[primary] if primary in channels else delay_record(record.acc, sampling_rate_hz, delay_s)
    return dataclasses.replace(record, acc=acc, channels=channels)


def make_passes(mismatch: Mismatch = Mismatch(), roughness_class: str = "C", seed: int = 1,
                noise_seed: int = 0, engine: str = "reference", scenario=None) -> PassSet:
    """The paper's two passes (or ``scenario``'s) made with ``mismatch``.

    Parameters
    ----------
    mismatch : Mismatch
    roughness_class, seed : the paper's case with this ISO 8608 class and phase seed (unless
        ``scenario`` is given).
    noise_seed : int
        Seed of the sensor noise (``Sensor.seed``).
    engine : str
        The engine that simulates the passes.
    """
    import engines

    from . import sensors
    from .model import Sensor, paper

    sc = scenario if scenario is not None else paper(roughness_class, seed=seed)
    fs = sc.sensor.sampling_rate_hz
    stated = sc.vehicle
    true_sc = dataclasses.replace(true_scenario(sc, mismatch),
                                  sensor=Sensor(sampling_rate_hz=fs,
                                                noise_percent_rms=mismatch.noise_percent_rms,
                                                seed=noise_seed))
    eng = engines.get(engine)
    records = []
    for i in range(len(sc.passes)):
        rec = delay_channels(eng.simulate(true_sc, i), fs, mismatch.timing_offset_samples / fs)
        records.append(sensors.apply_to_record(rec, true_sc.sensor, i))
    masses = [stated.total_mass_kg + p.added_mass_kg for p in sc.passes]
    return PassSet(scenario=true_sc, records=records, stated_vehicle=stated,
                   stated_masses_kg=masses, mismatch=mismatch)


def estimate(ps: PassSet, estimator: str = "robust", **options):
    """The estimate from ``ps`` with what a user states (nominal vehicle and masses).

    ``estimator="robust"``: ``estimator.RobustEstimator`` (``options`` to its constructor);
    ``"paper"``: ``estimator.DoublePassEstimator`` on the first two passes with the true initial
    state of each (the paper's assumption; ``options``: ``integration_order``).
    """
    import estimator as est_pkg

    sc, recs, veh = ps.scenario, ps.records, ps.stated_vehicle
    fs = sc.sensor.sampling_rate_hz
    if estimator == "robust":
        est = est_pkg.RobustEstimator(veh.stiffness_N_m, veh.damping_N_s_m, sc.bridge.span_m, **options)
        return est.estimate([r.acc for r in recs], ps.stated_masses_kg,
                            [p.speed_m_s for p in sc.passes], fs,
                            start_positions_m=[float(r.x[0]) for r in recs])
    if estimator == "paper":
        m1, m2 = ps.stated_masses_kg[:2]
        est = est_pkg.DoublePassEstimator(m1, veh.stiffness_N_m, veh.damping_N_s_m, m2 / m1, **options)
        r1, r2 = recs[:2]
        n = min(r1.acc.size, r2.acc.size)
        return est.estimate(r1.acc[:n], r2.acc[:n], fs, sc.passes[0].speed_m_s,
                            start_position_m=float(r1.x[0]),
                            initial_displacement_m=(r1.truth["vehicle_disp"][0], r2.truth["vehicle_disp"][0]),
                            initial_velocity_m_s=(r1.truth["vehicle_vel"][0], r2.truth["vehicle_vel"][0]),
                            span_m=sc.bridge.span_m)
    raise ValueError(f"estimator must be 'robust' or 'paper'; got {estimator!r}")


def score(ps: PassSet, est, band_m=(0.5, 10.0)) -> dict:
    """err2 [fraction] over the span: full band (the paper's eq. 34; NaN for the robust
    estimate, which does not estimate the offset, trend and out-of-band content) and
    band-limited (both band-limited over the estimate's whole window), and for an estimate with
    a band the fraction of the span's samples where the band-limited truth lies inside it."""
    import estimator as est_pkg
    from .runs import band_metrics

    span = ps.scenario.bridge.span_m
    true = ps.true_roughness.height(est.x)
    out = band_metrics(est.x, est.roughness, true, span, band_m)
    robust = getattr(est, "lower_band", None) is not None
    # full band: the paper's eq. 34 as it is; not defined for the robust estimate, whose offset,
    # trend and out-of-band content are not estimated
    out["err2"] = (float("nan") if robust else
                   est_pkg.profile_errors(est.x, est.roughness, true, span)["err2"])
    if robust:
        on = est_pkg.on_bridge(est.x, span)
        tb = est_pkg.band_limit(est.x, true, est.band_m)
        inside = (tb >= est.lower_band) & (tb <= est.upper_band)
        out["coverage"] = float(np.mean(inside[on]))
    return out


def monte_carlo_cases(n_cases: int = 50, seed: int = 0, max_noise_percent: float = 5.0,
                      roughness_class: str = "C"):
    """``n_cases`` random cases for the band's coverage (issue 16): each draws a roughness seed,
    white noise uniform in [0, ``max_noise_percent``] % (a fifth of them noise-free), and every
    mismatch of :class:`Mismatch` at random within the issue's ranges: a timing offset of the
    acceleration uniform within half a sample (not stated to the estimator), the
    linear-backward slope in half the cases (its damper delay stated in half of those), k_v and
    c_v off by up to 10 %, the added mass by up to 2 %, a jump at the record's start in a
    quarter. Returns dicts with ``mismatch``, ``seed``, ``noise_seed`` and the estimator
    options a user would give (``damper_delay_s`` when stated)."""
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(int(n_cases)):
        noise = 0.0 if rng.uniform() < 0.2 else float(rng.uniform(0.0, max_noise_percent))
        slope = "linear-backward" if rng.uniform() < 0.5 else "analytic"
        m = Mismatch(timing_offset_samples=float(rng.uniform(-0.5, 0.5)), slope=slope,
                     stiffness_error=float(rng.uniform(-0.1, 0.1)),
                     damping_error=float(rng.uniform(-0.1, 0.1)),
                     added_mass_error=float(rng.uniform(-0.02, 0.02)),
                     jump_start=bool(rng.uniform() < 0.25), noise_percent_rms=noise)
        options = {}
        if slope != "analytic" and rng.uniform() < 0.5:
            options["damper_delay_s"] = 0.5e-3        # half a sample at the paper's 1 kHz
        cases.append({"mismatch": m, "seed": int(rng.integers(1, 10_000)),
                      "noise_seed": int(rng.integers(0, 2**31)), "options": options,
                      "roughness_class": roughness_class})
    return cases


def coverage_study(cases, engine: str = "reference", progress=None, band_m=(0.5, 10.0),
                   scenario=None) -> dict:
    """The robust estimator's 95 % band on each case of :func:`monte_carlo_cases`: per case the
    band err2 and the fraction of the span's samples where the band-limited truth lies in the
    band; pooled, the coverage over all the cases' samples. ``scenario``: the base scenario of
    every case instead of the paper's (its roughness re-drawn with each case's seed)."""
    import estimator as est_pkg

    rows, inside, total = [], 0, 0
    for case in cases:
        base = None
        if scenario is not None:
            spec = dict(scenario.roughness.spec, seed=case["seed"])
            base = dataclasses.replace(scenario, roughness=type(scenario.roughness).from_spec(spec))
        ps = make_passes(case["mismatch"], case["roughness_class"], case["seed"],
                         case["noise_seed"], engine=engine, scenario=base)
        est = estimate(ps, "robust", band_m=band_m, **case["options"])
        s = score(ps, est, band_m)
        on = est_pkg.on_bridge(est.x, ps.scenario.bridge.span_m)
        n_on = int(on.sum())
        inside += int(round(s["coverage"] * n_on))
        total += n_on
        rows.append({"label": case["mismatch"].label(), "seed": case["seed"],
                     "stated": dict(case["options"]), "err2_band": s["err2_band"],
                     "coverage": s["coverage"],
                     "std_parts_rms_m": {k: float(np.sqrt(np.mean(v[on] ** 2)))
                                         for k, v in est.std_parts.items()}})
        if progress:
            progress()
    return {"cases": rows, "coverage": inside / total if total else float("nan"),
            "confidence": 0.95, "samples": total}


# ---------------------------------------------------------------------- vbi study mismatch
#: The mismatch study's axes: name -> (label, values). Each is varied alone from the passes the
#: suite's engine makes of the paper's case; the estimators are told the nominal model.
STUDY_AXES = {
    "timing_offset_samples": ("acceleration delay [samples] (not stated)",
                              [-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0]),
    "stiffness_error_pct": ("stated k_v error [%]", [-10.0, -5.0, 0.0, 5.0, 10.0]),
    "damping_error_pct": ("stated c_v error [%]", [-10.0, -5.0, 0.0, 5.0, 10.0]),
    "added_mass_error_pct": ("stated added-mass error [%]", [-2.0, -1.0, 0.0, 1.0, 2.0]),
    "slope": ("profile slope representation", ["analytic", "linear-backward",
                                               "linear-backward, stated"]),
}
#: The estimators the study compares: the robust one, the paper's with its automatic quadrature
#: and the paper's with a plain trapezoidal rule.
STUDY_ESTIMATORS = {"robust": ("robust", {}), "paper": ("paper", {}),
                    "paper, trapezoidal": ("paper", {"integration_order": 2, "start": "smooth"})}


def _study_case(base, lb, axis, value):
    """The passes and the estimator options of one point of the study."""
    fs = base.scenario.sensor.sampling_rate_hz
    ps, robust_options = base, {}
    if axis == "timing_offset_samples" and value:
        recs = [dataclasses.replace(r, acc=delay_record(r.acc, fs, value / fs)) for r in base.records]
        ps = dataclasses.replace(base, records=recs)
    elif axis in ("stiffness_error_pct", "damping_error_pct") and value:
        field = "stiffness_N_m" if axis.startswith("stiffness") else "damping_N_s_m"
        veh = dataclasses.replace(base.stated_vehicle, **{
            field: getattr(base.stated_vehicle, field) * (1 + value / 100.0)})
        ps = dataclasses.replace(base, stated_vehicle=veh)
    elif axis == "added_mass_error_pct" and value:
        m_v = base.stated_vehicle.mass_kg
        masses = [m_v + (m - m_v) * (1 + value / 100.0) for m in base.stated_masses_kg]
        ps = dataclasses.replace(base, stated_masses_kg=masses)
    elif axis == "slope" and value != "analytic":
        ps = lb
        if value.endswith("stated"):
            robust_options = {"damper_delay_s": 0.5 / fs}
    return ps, robust_options


def mismatch_study(seeds=(1, 2, 3), roughness_class: str = "C", axes=None, engine="reference",
                   progress=None) -> dict:
    """``vbi study mismatch``: err2 of both estimators against each mismatch of
    :data:`STUDY_AXES`, varied alone, on the paper's case (class ``roughness_class``, one
    profile per seed). Rows: axis, value, estimator, seed, full-band err2 (paper eq. 34, over the
    span) and band-limited err2 (0.5-10 m, over the estimate's window)."""
    axes = list(STUDY_AXES) if axes is None else list(axes)
    bad = [a for a in axes if a not in STUDY_AXES]
    if bad:
        raise ValueError(f"unknown mismatch axes {bad}; choose from {list(STUDY_AXES)}")
    rows = []
    for seed in seeds:
        base = make_passes(Mismatch(), roughness_class, seed, engine=engine)
        lb = make_passes(Mismatch(slope="linear-backward"), roughness_class, seed, engine=engine)
        # the stated model is the nominal one: the passes' own scenario (true vehicle)
        for axis in axes:
            for value in STUDY_AXES[axis][1]:
                ps, robust_options = _study_case(base, lb, axis, value)
                for name, (kind, options) in STUDY_ESTIMATORS.items():
                    opts = dict(options, **(robust_options if kind == "robust" else {}))
                    s = score(ps, estimate(ps, kind, **opts))
                    rows.append({"axis": axis, "value": value, "estimator": name, "seed": int(seed),
                                 "err2": s["err2"], "err2_band": s["err2_band"],
                                 "coverage": s.get("coverage")})
                if progress:
                    progress()
    return {"rows": rows, "seeds": list(seeds), "roughness_class": roughness_class,
            "axes": {a: {"label": STUDY_AXES[a][0], "values": STUDY_AXES[a][1]} for a in axes},
            "estimators": list(STUDY_ESTIMATORS)}


def study_table(result: dict) -> list[dict]:
    """Mean err2 [%] (full band and band-limited) over the seeds, per axis, value, estimator."""
    out = []
    for axis, spec in result["axes"].items():
        for value in spec["values"]:
            for name in result["estimators"]:
                sel = [r for r in result["rows"] if r["axis"] == axis and r["value"] == value
                       and r["estimator"] == name]
                if sel:
                    out.append({"axis": axis, "value": value, "estimator": name,
                                "err2_pct": 100 * float(np.mean([r["err2"] for r in sel])),
                                "err2_band_pct": 100 * float(np.mean([r["err2_band"] for r in sel])),
                                "seeds": len(sel)})
    return out


def scenario_like(job, bridge: dict | None = None):
    """A scenario like a field job's (``scenarios.fielddata.FieldJob``): its vehicle, span,
    passes (masses and mean speeds), sampling rate and the record's stretch before and after the
    bridge; the bridge of ``bridge`` (``frequency_hz``, ``mass_kg``, ``damping_ratio``: known or
    identified) or else the paper's bridge scaled to the span (its mass per length and f1 L^2);
    an ISO 8608 class C profile (re-drawn per case). For :func:`coverage_study` on passes like
    a user's."""
    from .model import Bridge, Pass, Scenario, Sensor, Vehicle
    from .roughness import Roughness

    veh = job.vehicle
    span = veh.span_m
    paper_bridge = Bridge()
    b = dict(bridge or {})
    mass = b.get("mass_kg") or paper_bridge.mass_per_length_kg_m * span
    f1 = b.get("frequency_hz") or paper_bridge.natural_frequency_hz() * (paper_bridge.span_m / span) ** 2
    mbar = mass / span
    ei = mbar * (2.0 * span ** 2 * f1 / math.pi) ** 2          # paper eq. 13 solved for EI
    bridge_ = Bridge(span_m=span, flexural_rigidity_N_m2=ei, mass_per_length_kg_m=mbar,
                     damping_ratio=float(b.get("damping_ratio") or paper_bridge.damping_ratio))
    m_v = veh.mass_kg
    passes = tuple(Pass(float(p.speed_m_s), max(0.0, float(p.mass_kg - m_v))) for p in job.passes)
    before = max(0.0, -max(float(p.x[0]) for p in job.passes))
    after = max(0.0, min(float(p.x[-1]) for p in job.passes) - span)
    return Scenario(bridge=bridge_, vehicle=Vehicle(m_v, veh.stiffness_N_m, veh.damping_N_s_m),
                    roughness=Roughness.iso8608("C", 1), passes=passes,
                    sensor=Sensor(sampling_rate_hz=float(job.passes[0].sampling_rate_hz)),
                    approach_length_m=before, departure_length_m=after, name="like the job")


def targets_table(seed: int = 1, noise_seed: int = 3, noise_percent: float = 1.0) -> list[dict]:
    """Issue 16's targets on the suite's passes: for each case of :data:`TARGET_CASES`, the
    robust estimator's band err2 noise-free and at ``noise_percent`` % noise (a half-sample
    damper delay stated as a user knowing the simulator would), and the paper estimator's
    full-band and band err2 noise-free with its automatic quadrature and with the trapezoidal
    rule (true initial state)."""
    rows = []
    for name, m in TARGET_CASES.items():
        opts = {"damper_delay_s": 0.5e-3} if m.slope != "analytic" else {}
        clean = make_passes(m, seed=seed)
        noisy = make_passes(dataclasses.replace(m, noise_percent_rms=noise_percent), seed=seed,
                            noise_seed=noise_seed)
        rob0, rob1 = (score(ps, estimate(ps, "robust", **opts)) for ps in (clean, noisy))
        auto = score(clean, estimate(clean, "paper"))
        trap = score(clean, estimate(clean, "paper", integration_order=2, start="smooth"))
        rows.append({"case": name, "robust_noise_free_pct": 100 * rob0["err2_band"],
                     "robust_noisy_pct": 100 * rob1["err2_band"],
                     "robust_noise_free_coverage_pct": 100 * rob0["coverage"],
                     "paper_auto_pct": 100 * auto["err2"], "paper_trapezoid_pct": 100 * trap["err2"],
                     "paper_auto_band_pct": 100 * auto["err2_band"],
                     "paper_trapezoid_band_pct": 100 * trap["err2_band"]})
    return rows


if __name__ == "__main__":                  # python -m scenarios.mismatch [SEED [NOISE_SEED]]
    import sys

    from .report import format_table

    args = [int(a) for a in sys.argv[1:3]]
    table = targets_table(*args)
    print(f"issue 16 targets, class C seed {args[0] if args else 1}, noise seed "
          f"{args[1] if len(args) > 1 else 3}: robust band err2 (0.5-10 m) noise-free and at 1 % "
          f"noise; paper full-band err2 (band err2) noise-free, automatic quadrature / trapezoidal")
    print(format_table(table, [("case", "passes made with", ""),
                               ("robust_noise_free_pct", "robust 0 % [%]", ".3f"),
                               ("robust_noisy_pct", "robust 1 % [%]", ".3f"),
                               ("robust_noise_free_coverage_pct", "band covers [%]", ".1f"),
                               ("paper_auto_pct", "paper auto [%]", ".3f"),
                               ("paper_trapezoid_pct", "paper trapezoid [%]", ".3f"),
                               ("paper_auto_band_pct", "(band) auto", ".3f"),
                               ("paper_trapezoid_band_pct", "(band) trapezoid", ".3f")]))
