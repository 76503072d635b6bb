"""``vbi estimate``: a bridge's roughness profile from measured passes of an instrumented vehicle.

    vbi estimate PASS1 PASS2 [PASS...] --vehicle VEHICLE.toml --mass M1 M2 [...] --out DIR
    vbi estimate --job JOB.toml --out DIR

Pass, vehicle and job files are described in :mod:`scenarios.fielddata`, which reads and checks
them (every error names the file, the column and the problem; nothing is written on an error).

Estimator: ``estimator.robust.RobustEstimator`` (the default: any number of passes, unknown
initial state, an uncertainty band), or with ``--estimator paper`` the paper's estimator
(``estimator.DoublePassEstimator``, exactly two passes, combined sample by sample) with a zero
initial state: the vehicle at rest and in static equilibrium at the first sample.
That leaves the estimate offset by the (unknown) roughness under the wheel at the first sample;
the slope, the PSD and the class do not depend on it.

Outputs in ``--out`` (all written at the end, all or nothing):

* ``profile.csv``: ``x [m]`` (from the left support, over the bridge), ``roughness [m]``,
  ``lower [m]``, ``upper [m]`` (the estimator's uncertainty band; NaN when it has none);
* ``profile.png``: the profile (and band) and its displacement PSD with the fitted ISO 8608
  lines and the class limits;
* ``summary.json``: inputs, estimator, band, the truth-free pass-to-pass consistency metrics,
  the ISO 8608 class (:mod:`estimator.iso8608`), and what was not available;
* ``estimate.rrd``: a Rerun recording (``viz.rerun.save_estimate``): the profile and its band,
  the passes' accelerations, the PSD with the ISO 8608 lines, the summary.

The figure and the recording are made in helper processes (:mod:`scenarios.forked`) that import
matplotlib and Rerun while the passes are read and the estimate is computed (``--serial``: in
this process). The files are the same either way (the recording's internal chunk ids differ from
run to run, as Rerun makes them; ``rerun rrd compare`` finds the recordings equal).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

#: Columns whose units the options can state.
_UNIT_COLUMNS = ("t", "acc", "x", "speed")

#: Every input file and key, for ``vbi estimate --help`` (README.md, "Field data", says the same).
FORMATS_HELP = """\
input files
  pass file (.csv): '#' lines are comments; a header names the columns, each with an optional
    unit in brackets, e.g. 't [s],x [m],acc [m/s^2]'; delimiter ',' ';' or tab.
    t (or time) and acc (or acceleration) are required; x (or position: the wheel's position
    along the record) or speed are optional (without both, give --speed). Other columns are
    ignored. Units: t s, ms, us; acc m/s^2, g, mg, cm/s^2, gal; x m, cm, mm, km; speed m/s,
    km/h (SI assumed when neither the header nor --<col>-unit states one). acc: vertical,
    positive upward, gravity removed (or --remove-gravity).
  pass file (.mat, MATLAB v4-v7.2): vectors t, acc and optionally x or speed (other names with
    --mat-t etc.; units with --t-unit etc.).
  vehicle file (TOML):
    [vehicle]  mass_kg (m_v, empty), stiffness_N_m (k_v), damping_N_s_m (c_v)
    [bridge]   span_m, start_m (the left support's position along the record's x, or along
               the distance travelled when the file gives speed or no position);
               optional frequency_hz, damping_ratio, mass_kg (what is known of the bridge)
    [timing]   optional acc_delay_s, damper_delay_s, std_s (as --acc-delay etc.)
  job file (TOML): vehicle = "vehicle.toml"; [[passes]] with file and mass_kg (total) or
    added_mass_kg (on top of m_v), optional speed_m_s and bridge_start_m; paths relative to
    the job file. Passes are ordered lightest first.
outputs (in --out)
  profile.csv   x [m] (from the left support, over the bridge), roughness [m], lower [m],
                upper [m] (the band; NaN without one), roughness_full [m] (before the band
                limit: what vbi score band-limits over the span)
  profile.erd   the roughness column as an ERD profile (ProVAL and LTPP's format, mm)
  profile.png, estimate.rrd, summary.json (inputs, estimator, band and its parts, vehicle fit,
                ISO 8608 class, warnings)
"""


def add_arguments(p):
    p.add_argument("passes", nargs="*", metavar="PASS",
                   help="pass files (.csv or .mat), from the lightest to the heaviest vehicle")
    p.add_argument("--job", metavar="JOB.toml", help="a job file naming the vehicle file and the "
                   "passes with their masses (instead of PASS, --vehicle and --mass)")
    p.add_argument("--vehicle", metavar="VEHICLE.toml",
                   help="m_v, k_v, c_v and the bridge's span and start along the record")
    p.add_argument("--mass", type=float, nargs="+", metavar="KG",
                   help="the vehicle's total mass in each pass [kg]")
    p.add_argument("--added-mass", type=float, nargs="+", metavar="KG",
                   help="or the mass added to m_v in each pass [kg]")
    p.add_argument("--speed", type=float, metavar="M_S",
                   help="constant speed [m/s] of passes whose files have no x or speed column")
    for col in _UNIT_COLUMNS:
        p.add_argument(f"--{col}-unit", metavar="UNIT",
                       help=f"unit of the {col} column where the file states none")
    for col in _UNIT_COLUMNS:
        p.add_argument(f"--mat-{col}", metavar="NAME", help=f".mat variable holding {col} "
                       f"(default {col!r})")
    p.add_argument("--resample", action="store_true",
                   help="interpolate non-uniformly sampled passes onto a uniform grid")
    p.add_argument("--remove-gravity", action="store_true",
                   help="subtract gravity from accelerations that still contain it: one "
                        "constant for every pass, the mean of the passes' means")
    p.add_argument("--bridge-frequency", type=float, metavar="HZ",
                   help="the bridge's known first frequency f1 [Hz] (robust estimator; overrides "
                        "the vehicle file's [bridge] frequency_hz)")
    p.add_argument("--bridge-damping", type=float, metavar="RATIO",
                   help="its known damping ratio, in (0, 1) ([bridge] damping_ratio)")
    p.add_argument("--bridge-mass", type=float, metavar="KG",
                   help="its known total mass [kg] ([bridge] mass_kg), combined with the data "
                        "with a 20 %% standard uncertainty")
    p.add_argument("--band", type=float, nargs=2, metavar=("SHORTEST", "LONGEST"),
                   help="roughness wavelength band [m] (default 0.5 10)")
    p.add_argument("--estimator", choices=("auto", "robust", "paper"), default="auto",
                   help="auto (default) = robust: estimator.robust.RobustEstimator; paper: the paper's "
                        "two-pass estimator")
    g = p.add_argument_group("robust estimator: the model's timing and vehicle")
    g.add_argument("--acc-delay", type=float, metavar="S",
                   help="how late the acceleration record is against the positions [s] (a sensor's "
                        "anti-alias filter group delay; [timing] acc_delay_s)")
    g.add_argument("--damper-delay", type=float, metavar="S",
                   help="how late the damper's road input is against the spring's [s] (a simulator "
                        "that takes the profile's rate as a backward difference over its step h: "
                        "h/2; [timing] damper_delay_s)")
    g.add_argument("--timing-std", type=float, metavar="S",
                   help="standard uncertainty of the timing after those delays [s] (default half a "
                        "sample; [timing] std_s)")
    g.add_argument("--vehicle-model", choices=("fit", "fixed"), default="fit",
                   help="fit (default): k_v, c_v and the added masses estimated from the passes, "
                        "pulled toward the stated values; fixed: used as stated")
    g = p.add_argument_group("paper estimator: the initial state and the quadrature")
    g.add_argument("--initial-displacement", type=float, nargs=2, metavar=("U1", "U2"),
                   help="u_v of each pass at its first sample [m] (default 0 0: static equilibrium)")
    g.add_argument("--initial-velocity", type=float, nargs=2, metavar=("V1", "V2"),
                   help="du_v/dt of each pass at its first sample [m/s] (default 0 0: at rest)")
    g.add_argument("--initial-roughness", type=float, metavar="M",
                   help="R at the first sample [m] (default (lambda u1 - u2) / (lambda - 1))")
    g.add_argument("--integration-order", default="auto", metavar="N",
                   help="quadrature stencil, 2 (trapezoidal) to 12, or auto (default: the "
                        "trapezoidal rule unless the sixth order makes the passes 1.5 times more "
                        "consistent off the bridge)")
    g.add_argument("--integration-start", default="auto",
                   choices=("auto", "smooth", "trapezoid", "extrapolate"),
                   help="the first interval of each integral (auto: smooth unless a record starts "
                        "with an unresolved step; then the most consistent reading)")
    p.add_argument("--out", default="results/estimate", help="output folder (default results/estimate)")
    p.add_argument("--json", metavar="PATH", help="also write the summary here")
    p.add_argument("--no-figure", action="store_true", help="skip profile.png")
    p.add_argument("--no-rerun", action="store_true", help="skip the Rerun recording")
    p.add_argument("--check-coverage", type=int, default=0, metavar="N",
                   help="robust estimator: measure its 95 %% band's coverage on N simulated sets of "
                        "passes like these (the vehicle, masses, speeds, rate and span; the bridge "
                        "as known or identified; noise 0-5 %% and the mismatches of vbi design "
                        "--coverage), in the summary; about 3 s a set")
    import argparse
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = FORMATS_HELP
    p.add_argument("--serial", action="store_true",
                   help="draw the figure and write the recording in this process (by default, on "
                        "Linux, helper processes import matplotlib and Rerun while the estimate is "
                        "computed; the files are the same)")


@dataclasses.dataclass
class FieldEstimate:
    """The estimate over the bridge and what the summary says about it.

    Attributes
    ----------
    x, roughness, lower, upper : ndarray
        Positions from the left support [m], the estimated profile and its uncertainty band [m]
        (NaN where the estimator gives none), over the bridge span.
    estimator : dict
        Name, implementation, assumptions and notes.
    uncertainty : dict
        Whether a band is available and what it is.
    consistency : dict
        Truth-free pass-to-pass metrics.
    iso : estimator.iso8608.Iso8608Fit
    warnings : list of str
    full : ndarray or None
        The profile before the band limit [m] over the bridge (the robust estimator's full
        resolution; the paper's estimate as it is): what ``vbi score`` band-limits over the span.
    curves : dict
        Further named curves over ``x`` [m] for inspection (in the Rerun recording): the bridge
        term the estimator removed and, for the robust estimator, each pass's band-limited wheel
        profile.
    """

    x: object
    roughness: object
    lower: object
    upper: object
    estimator: dict
    uncertainty: dict
    consistency: dict
    iso: object
    warnings: list
    curves: dict = dataclasses.field(default_factory=dict)
    full: object = None


# --------------------------------------------------------------------------------------------
# estimators

def _on_bridge(x, span_m):
    """``estimator.on_bridge`` with a millionth of a sample's tolerance: measured positions (or
    ones integrated from a speed column) carry rounding at the supports."""
    import estimator

    tol = 1e-6 * (x[-1] - x[0]) / (x.size - 1)
    return estimator.on_bridge(x + tol, span_m + 2 * tol)


def _paper(job, options=None) -> dict:
    """The paper's estimator on exactly two passes aligned sample by sample, zero initial state
    unless ``options`` give it (``initial_displacement_m``, ``initial_velocity_m_s``,
    ``initial_roughness_m``, ``integration_order``, ``start``)."""
    import numpy as np

    import estimator

    where = job.job_source or "the command line"
    if len(job.passes) != 2:
        raise ValueError(f"{where}: {len(job.passes)} passes; the paper's estimator takes exactly "
                         f"two (the default robust estimator combines more)")
    p1, p2 = job.passes
    fs = p1.sampling_rate_hz
    if abs(p2.sampling_rate_hz - fs) > 1e-3 * fs:
        raise ValueError(f"{p2.where('t')}: sampling rate {p2.sampling_rate_hz:.6g} Hz differs from "
                         f"{fs:.6g} Hz in {p1.source}; the paper's estimator combines the passes "
                         f"sample by sample (pass --resample to bring them to the first pass's rate)")
    dx = p1.dx_m
    x0 = max(p1.x[0], p2.x[0])
    i1, i2 = (int(np.argmin(np.abs(p.x - x0))) for p in (p1, p2))
    n = min(p1.x.size - i1, p2.x.size - i2)
    drift = np.abs(p1.x[i1:i1 + n] - p2.x[i2:i2 + n])
    if drift.max() > 0.5 * dx:
        raise ValueError(f"{p2.position_source}: the samples of {p2.source} drift from those of "
                         f"{p1.source} by up to {drift.max():.3g} m (mean speeds "
                         f"{p1.speed_m_s:.6g} and {p2.speed_m_s:.6g} m/s); the paper's estimator "
                         f"combines the passes sample by sample and needs them at the same positions "
                         f"to half a sample ({0.5 * dx:.3g} m); the default robust estimator aligns "
                         f"passes by position")
    warnings = []
    if job.vehicle.bridge_known():
        warnings.append(f"the paper's estimator does not use the known bridge properties "
                        f"{job.vehicle.bridge_known()} (the robust estimator does)")
    for p, i in ((p1, i1), (p2, i2)):
        if i > 0:
            warnings.append(f"{p.source}: the first {i} samples ({p.x[i] - p.x[0]:.3f} m) lie before "
                            f"the other pass's start and are cut; the zero initial state assumed "
                            f"at the new start is only approximate there")
    offset = float(np.max(drift)) / dx
    if offset > 0.1:
        warnings.append(f"the passes' samples are up to {offset:.2f} samples apart in position; "
                        f"the paper's estimator pairs them by index")
    veh = job.vehicle
    m1, m2 = veh.sprung_mass_kg(p1.mass_kg), veh.sprung_mass_kg(p2.mass_kg)
    lam = m2 / m1
    if veh.model is not None:
        warnings.append(f"the paper's estimator reads the {veh.model.model} vehicle as a sprung "
                        f"mass ({m1:g} kg on k = {veh.stiffness_N_m:g} N/m, c = "
                        f"{veh.damping_N_s_m:g} N s/m, massless wheel, body channel only): a model "
                        f"error of its own (the robust estimator uses the whole vehicle)")
    options = dict(options or {})
    state = {k: options.pop(k) for k in ("initial_displacement_m", "initial_velocity_m_s",
                                          "initial_roughness_m") if options.get(k) is not None}
    est = estimator.DoublePassEstimator(m1, veh.stiffness_N_m, veh.damping_N_s_m, lam,
                                        integration_order=options.get("integration_order", "auto"),
                                        start=options.get("start", "auto"))
    res = est.estimate(p1.acc[i1:i1 + n], p2.acc[i2:i2 + n], fs, p1.speed_m_s,
                       start_position_m=float(p1.x[i1]), span_m=veh.span_m, **state)
    x = p1.x[i1:i1 + n]
    # eqs. 26-27: ans2 - ans1 = (lambda - 1)(c_v du_b/dt + k_v u_b) under the wheel
    bridge_term = (res.ans2 - res.ans1) / ((lam - 1.0) * veh.stiffness_N_m)
    on = _on_bridge(x, veh.span_m)
    rms = (lambda a: float(np.sqrt(np.mean(a * a))) if a.size else float("nan"))
    on_rms, off_rms = rms(bridge_term[on]), rms(bridge_term[~on])
    consistency = {
        "bridge_term_on_bridge_rms_m": on_rms,
        "bridge_term_off_bridge_rms_m": off_rms,
        "bridge_term_off_to_on_ratio": off_rms / on_rms if on_rms > 0 else float("nan"),
        "bridge_term_definition": "(ans2 - ans1) / ((lambda - 1) k_v) = u_b + (c_v / k_v) du_b/dt "
                                  "under the wheel (paper eqs. 26-27): the bridge's deflection as "
                                  "the two passes see it; on the rigid approach and departure it "
                                  "should vanish, so its RMS there against its RMS on the bridge "
                                  "measures how consistent the passes are (noise, misalignment, "
                                  "initial state)",
    }
    deck_mean = float(np.mean(bridge_term[on])) if on.any() else float("nan")
    placement = _placement_warnings(x, np.abs(bridge_term), veh.span_m, "the bridge term")
    if (off_rms > 0 and deck_mean > 3.0 * off_rms
            and not any("off the stated" in w for w in placement)):
        warnings.append(_negated_warning(deck_mean, off_rms, "the bridge term (ans2 - ans1) / "
                                         "((lambda - 1) k_v)"))
    warnings += placement
    zero_state = not state
    info = {"name": "paper", "implementation": "estimator.DoublePassEstimator",
            "added_mass_ratio": lam, "mass_kg": m1, "integration_order": est.integration_order,
            "integration": res.integration,
            "initial_state": ("zero: each pass starts at rest in static equilibrium, so the profile "
                              "is offset by the roughness under the wheel at the first sample"
                              if zero_state else {k: v for k, v in state.items()}),
            "samples": int(n), "start_index": [i1, i2], "profile": "full resolution (the paper's "
            "estimate as it is)"}
    consistency["bridge_term_mean_on_bridge_m"] = deck_mean
    curves = {"bridge_term": bridge_term}
    return {"x": x, "roughness": res.roughness, "psd_roughness": res.roughness, "lower": None,
            "upper": None, "info": info, "consistency": consistency, "warnings": warnings,
            "curves": curves, "full": res.roughness}


def _negated_warning(value, noise, what) -> str:
    return (f"{what} rises over the deck under the heavier pass (mean {value:.3g} m against "
            f"{noise:.2g} m off it), where the deck sags under a heavier vehicle: are the "
            f"accelerations negated (the sensor's axis pointing down)? The estimators take them "
            f"positive upward; the profile comes out mirrored")


#: The passes' difference this many times larger (RMS) off the stated bridge than on it says the
#: bridge is not where the positions put it. Measured (paper's case, class C, robust estimator's
#: wheel profiles): 0.64 with the bridge where stated, 2.97 with positions given as the distance
#: travelled and start_m = 0 (the bridge 20 m later); 1.3-1.7 with 0.1-1 % sensor noise either
#: way (the tell needs passes whose difference is the deck's response, not noise).
PLACEMENT_RATIO = 2.5


def _placement_warnings(x, deviation, span_m, what, skip_m=0.0) -> list:
    """Warnings when the passes' deck response (``deviation``, its magnitude along ``x``) is
    larger off the stated bridge than on it (positions given as the distance travelled with the
    bridge's start wrong), or when the record starts exactly at the left support. The first
    ``skip_m`` of the record (an estimator's settling length) are left out."""
    import numpy as np

    out = []
    dx = (x[-1] - x[0]) / (x.size - 1)
    if abs(x[0]) < 0.5 * dx:
        out.append("the record starts exactly at the bridge's left support (x = 0): if the "
                   "positions are the distance travelled, [bridge] start_m must be where the "
                   "bridge starts along the record, not 0")
    keep = x >= x[0] + skip_m
    deck = keep & (x >= 0.0) & (x <= span_m)
    off = keep & ~deck
    if deck.sum() < 8 or off.sum() < 8:
        return out
    rms = lambda m: float(np.sqrt(np.mean(deviation[m] ** 2)))              # noqa: E731
    on_rms, off_rms = rms(deck), rms(off)
    if on_rms > 0 and off_rms > PLACEMENT_RATIO * on_rms:
        width = max(1, int(round(span_m / dx)))
        xs, dev = x[keep], deviation[keep]
        power = np.convolve(dev ** 2, np.ones(width), mode="valid") / width
        start = float(xs[int(np.argmax(power))]) if power.size else float("nan")
        out.append(f"the passes differ {off_rms / on_rms:.2g} times more (RMS) off the stated "
                   f"bridge 0 .. {span_m:g} m than on it ({what}), most over x = {start:.3g} .. "
                   f"{start + span_m:.3g} m: is the bridge's start along the record ([bridge] "
                   f"start_m, or bridge_start_m in the job file) right?")
    return out


#: A band filter's window that ends closer to the bridge than this fraction of the band's longest
#: wavelength is worth a warning. Measured on the paper's class C profile (band 0.5-10 m, the
#: window from 20 m before the bridge): the band-limited truth over the span moves, against a
#: window reaching far beyond, by 14 % RMS for a window ending at the bridge's end, 22 % at
#: 2.5 m after, 2.3 % at 5 m, 0.7 % at 10 m.
WINDOW_MARGIN = 0.5


def _window_warnings(x_window, span_m, band_m) -> list:
    """A band filter's window that ends (or starts) within half the band's longest wavelength
    of the bridge: the band-limited profile's ends carry the filter's end effect, and a reference
    band-limited over another window disagrees there."""
    out = []
    before, after = -x_window[0], x_window[1] - span_m
    for side, gap in (("starts", before), ("ends", after)):
        if gap < WINDOW_MARGIN * band_m[1] - 1e-9:
            out.append(f"the passes' common stretch {side} {max(gap, 0.0) + 0.0:.3g} m "
                       f"{'before' if side == 'starts' else 'after'} the bridge, less than half "
                       f"the band's longest wavelength ({band_m[1]:g} m): the band filter's window "
                       f"{side} there, so the band-limited profile near that end of the bridge "
                       f"carries the filter's end effect (14 % RMS over the span on the paper's "
                       f"case for a window ending at the bridge's end); a reference must be "
                       f"band-limited over the same window (vbi score uses the span alone)")
    return out


def _robust(job, options=None) -> dict:
    """The robust estimator; ``options`` (``acc_delay_s``, ``damper_delay_s``, ``timing_std_s``,
    ``vehicle_model``) over the vehicle file's [timing]."""
    import numpy as np

    from estimator.robust import RobustEstimator

    veh = job.vehicle
    opts = {"acc_delay_s": veh.acc_delay_s, "damper_delay_s": veh.damper_delay_s,
            "timing_std_s": veh.timing_std_s}
    opts.update({k: v for k, v in (options or {}).items() if v is not None})
    est = RobustEstimator(veh.stiffness_N_m, veh.damping_N_s_m, veh.span_m, band_m=job.band_m,
                          bridge_frequency_hz=veh.bridge_frequency_hz,
                          bridge_damping_ratio=veh.bridge_damping_ratio,
                          bridge_mass_kg=veh.bridge_mass_kg, diagnose=True, **opts)
    res, reading, reading_warnings = robust_estimate(est, job)
    from estimator import band_limit

    x = np.asarray(res.x, float)
    curves = {"bridge_term": np.asarray(res.bridge_term_band, float)}
    # per pass, the reference contact's wheel profile (a two-axle vehicle's rear axle is a row
    # of its own: res.vehicle["entries"])
    entries = res.vehicle.get("entries") or [[k, 0] for k in range(len(job.passes))]
    first = [i for i, (j, c) in enumerate(entries) if c == 0]
    wheel_profiles = np.asarray(res.wheel_profiles)[first]
    for k, w in enumerate(wheel_profiles):
        curves[f"wheel_profile_pass_{k + 1}"] = band_limit(x, w, job.band_m)
    info = {"name": "robust", "implementation": "estimator.robust.RobustEstimator",
            "profile": f"band-limited to {job.band_m[0]:g}-{job.band_m[1]:g} m (offset and trend "
                       f"are unobservable without the initial state)",
            "initial_state": "unknown (not needed)", "confidence": res.confidence,
            "band_limited_over_m": [float(x[0]), float(x[-1])],
            "band_limited_over_note": "the band filter ran over the passes' whole common stretch "
                                      "(not the bridge alone); band-limit a reference profile over "
                                      "the same window before comparing",
            "bridge": res.bridge, "vehicle": res.vehicle, "timing": res.timing,
            "vehicle_reading": reading}
    warnings = list(reading_warnings)
    from estimator.robust import residual_warning
    if residual_warning(res):
        warnings.append(residual_warning(res))
    if x[0] > -est.settle_m:
        warnings.append(f"the passes' common record starts {max(0.0, -x[0]):.3g} m before the bridge, "
                        f"less than the estimator's settling length {est.settle_m:g} m: the start "
                        f"of the profile is less reliable than its uncertainty band says")
    b = res.bridge
    if veh.bridge_mass_kg is not None and b.get("prior") == "applied" and 0 < b["theta_std"] < math.inf:
        tp = 2.0 / veh.bridge_mass_kg
        sp = est.bridge_mass_rel_std * tp
        if abs(b["theta"] - tp) > 4.0 * math.hypot(b["theta_std"], sp):
            fitted = f"{2.0 / b['theta'] / 1e3:.4g} t" if b["theta"] > 0 else "no positive mass"
            warnings.append(f"the known bridge mass {veh.bridge_mass_kg / 1e3:.4g} t disagrees with "
                            f"the passes' fit ({fitted}, z = {b['z']:.3g}) by more than 4 standard "
                            f"deviations; it was used as given")
    # where the heaviest and lightest passes' wheel profiles differ (the deck's sag and
    # vibration under their different weights), about a line through the record after the
    # settling length (the unknown initial states' offset and trend)
    masses = np.array([p.mass_kg for p in job.passes])
    heavy = wheel_profiles[masses == masses.max()].mean(axis=0)
    light = wheel_profiles[masses == masses.min()].mean(axis=0)
    after = x >= x[0] + est.settle_m
    line = np.polyfit(x[after], (heavy - light)[after], 1)
    resid = np.where(after, heavy - light - np.polyval(line, x), 0.0)
    placement = _placement_warnings(x, np.abs(resid), veh.span_m, "the heaviest and lightest "
                                    "passes' wheel profiles' difference", skip_m=est.settle_m)
    sag = res.diagnostics.get("sag")
    misplaced = any("off the stated" in w for w in placement)   # then the deck is elsewhere
    if sag and not misplaced and sag["mean_on_deck_m"] > 3.0 * sag["rms_off_deck_m"] > 0:
        warnings.append(_negated_warning(sag["mean_on_deck_m"], sag["rms_off_deck_m"],
                                         "the difference of the heaviest and lightest passes' "
                                         "wheel profiles"))
    warnings += placement
    warnings += _window_warnings((float(x[0]), float(x[-1])), veh.span_m, job.band_m)
    v = res.vehicle
    if v.get("fitted") and reading == "sprung_mass":
        moved = [f"{name} {100 * (got / stated - 1):+.2g} %" for name, got, stated in (
            ("k_v", v["stiffness_N_m"], veh.stiffness_N_m), ("c_v", v["damping_N_s_m"], veh.damping_N_s_m))
            if abs(got / stated - 1) > 0.02]
        if moved:
            warnings.append(f"the passes put the vehicle at {', '.join(moved)} from the vehicle "
                            f"file's (used so; the passes determine only m/c_v and k_v/c_v)")
    consistency = {"noise_std_band_m": res.noise_std_band,
                   "residual_on_off_deck": res.diagnostics.get("residual"),
                   "noise_definition": "standard deviation of one pass's band-limited wheel profile "
                                       "about the passes' mean (pass-to-pass residuals)"}
    return {"x": x, "roughness": np.asarray(res.roughness_band, float),
            "psd_roughness": np.asarray(res.roughness, float),
            "lower": np.asarray(res.lower_band, float), "upper": np.asarray(res.upper_band, float),
            "info": info, "consistency": consistency, "warnings": warnings, "curves": curves,
            "full": np.asarray(res.roughness, float),
            "std_parts": {k: np.asarray(val, float) for k, val in res.std_parts.items()}}


def robust_estimate(est, job) -> tuple:
    """``est.estimate`` on the job's passes: ``(result, reading, warnings)``. A vehicle file that
    describes a vehicle with several DOFs, and passes that hold every one of its channels, give
    the whole vehicle (``reading="linear"``: each contact's profile from all channels, weighted
    by their noise; ``RobustEstimator.estimate``'s ``vehicle``); otherwise the body's channel
    through the vehicle's sprung-mass reading (``"sprung_mass"``; for a vehicle with axles that
    is the massless-wheel assumption, said in ``warnings``)."""
    veh = job.vehicle
    fs = [p.sampling_rate_hz for p in job.passes]
    motion = dict(positions_m=[p.x for p in job.passes])
    names = veh.channel_names
    if names:
        missing = sorted({c for p in job.passes for c in names[1:] if c not in p.channels})
        if not missing:
            res = est.estimate([p.readings(names) for p in job.passes],
                               [p.mass_kg for p in job.passes], [p.speed_m_s for p in job.passes],
                               fs, vehicle=veh.model, **motion)
            return res, "linear", []
        warnings = [f"the passes lack the {veh.model.model} vehicle's channels {missing} "
                    f"({veh.source}); the body's channel alone was read through the vehicle's "
                    f"sprung-mass reading (massless wheel), a model error of its own"]
    else:
        warnings = []
    res = est.estimate([p.acc for p in job.passes], [veh.sprung_mass_kg(p.mass_kg) for p in job.passes],
                       [p.speed_m_s for p in job.passes], fs, **motion)
    return res, "sprung_mass", warnings


def _pass_pairs(job, x_bridge) -> list[dict]:
    """Agreement of each pair of passes' accelerations over the bridge, at the same positions:
    their correlation and the shift [m] (within +-2 m) that maximizes it, which is 0 for passes
    whose positions agree (the passes differ in mass, so their accelerations differ anyway)."""
    import numpy as np

    accs = [np.interp(x_bridge, p.x, p.acc) for p in job.passes]
    accs = [a - a.mean() for a in accs]
    dx = (x_bridge[-1] - x_bridge[0]) / (x_bridge.size - 1)
    max_lag = min(x_bridge.size // 4, int(round(2.0 / dx)))
    nfft = 1 << int(math.ceil(math.log2(2 * x_bridge.size)))
    out = []
    for i in range(len(accs)):
        for j in range(i + 1, len(accs)):
            a, b = accs[i], accs[j]
            denom = float(np.sqrt(np.sum(a * a) * np.sum(b * b)))
            xc = np.fft.irfft(np.conj(np.fft.rfft(a, nfft)) * np.fft.rfft(b, nfft), nfft)
            lags = np.arange(-max_lag, max_lag + 1)
            c = xc[lags % nfft]
            k = int(np.argmax(c))
            shift = float(lags[k])
            if 0 < k < c.size - 1:                      # parabolic refinement
                den = c[k - 1] - 2 * c[k] + c[k + 1]
                shift += 0.5 * (c[k - 1] - c[k + 1]) / den if den != 0 else 0.0
            out.append({"passes": [i + 1, j + 1],
                        "acc_correlation": float(np.dot(a, b)) / denom if denom > 0 else float("nan"),
                        "best_shift_m": float(shift * dx)})
    return out


#: A mean acceleration [m/s^2] above this (gravity removed) is worth a warning: a pass's dynamic
#: mean is a few hundredths (the vehicle's change of vertical speed over the record).
MEAN_ACC_WARN_M_S2 = 0.5


def _input_warnings(job) -> list[str]:
    """What the checks let through but a user should hear about: SI units assumed, a mean
    acceleration far from zero, the same record given twice."""
    import numpy as np

    out = []
    for p in job.passes:
        assumed = [f"{col} in {text.split(' ')[0]}" for col, text in p.info.get("units", {}).items()
                   if text.endswith("(assumed)")]
        if assumed:
            out.append(f"{p.source}: no units stated, so SI assumed: {', '.join(assumed)} (say so in "
                       f"the header, e.g. 'speed [km/h]', or with --speed-unit etc.)")
        mean = float(np.mean(p.acc))
        if abs(mean) > MEAN_ACC_WARN_M_S2:
            out.append(f"{p.where('acc')}: the mean acceleration is {mean:.3g} m/s^2, far from 0 "
                       f"(an offset, or a tilted sensor axis?): its double integral distorts the "
                       f"estimate")
    for i, a in enumerate(job.passes):
        for b in job.passes[i + 1:]:
            if a.acc.shape == b.acc.shape and np.array_equal(a.acc, b.acc):
                out.append(f"{a.source} and {b.source} hold the same acceleration record: the "
                           f"passes must be separate crossings")
    return out


#: A pass's mass above this multiple of the vehicle file's m_v (the empty vehicle) is said.
MASS_RATIO_WARN = 1.5
#: A searched bridge frequency this far (relative) from a known one is said.
FREQUENCY_MISMATCH_WARN = 0.1


def consistency_warnings(job, pairs, x_bridge, method: str) -> list[str]:
    """What contradicts itself in an estimate's input, said (issue 13): passes that line up
    only when shifted, pass masses that contradict the vehicle file's m_v, and a known bridge
    frequency that contradicts the passes' own fit (robust estimator)."""
    out = _alignment_warnings(job, pairs, x_bridge) + _mass_warnings(job)
    if method != "paper" and job.vehicle.bridge_frequency_hz is not None:
        out += _known_frequency_warnings(job)
    return out


def _alignment_warnings(job, pairs, x_bridge) -> list[str]:
    """A pair of passes whose accelerations agree clearly better shifted than as given (their
    best shift beyond half a sample and 2 cm): a bridge start or a position column is off.
    Passes differ in mass, so their correlation as given is below 1 anyway; the test is the
    gain from the shift."""
    import numpy as np

    dx = (x_bridge[-1] - x_bridge[0]) / (x_bridge.size - 1)
    out = []
    for pair in pairs:
        shift = pair["best_shift_m"]
        if not (abs(shift) > max(0.5 * dx, 0.02) and np.isfinite(pair["acc_correlation"])):
            continue
        i, j = (k - 1 for k in pair["passes"])
        a = np.interp(x_bridge, job.passes[i].x, job.passes[i].acc)
        b = np.interp(x_bridge + shift, job.passes[j].x, job.passes[j].acc)
        shifted = float(np.corrcoef(a - a.mean(), b - b.mean())[0, 1])
        if shifted > pair["acc_correlation"] + 0.1:
            pj = job.passes[j]
            out.append(f"{pj.source}: pass {j + 1} lines up with pass {i + 1} only when its positions "
                       f"are shifted by {-shift:+.3f} m (acceleration correlation "
                       f"{pair['acc_correlation']:.3f} as given, {shifted:.3f} shifted): its bridge "
                       f"start (bridge_start_m, or [bridge] start_m in the vehicle file) or its "
                       f"position column is probably off by that much; the estimate assumes the "
                       f"passes aligned")
    return out


def _mass_warnings(job) -> list[str]:
    """The lightest pass lighter than the empty vehicle, or much heavier than it."""
    mv = job.vehicle.mass_kg
    p = min(job.passes, key=lambda q: q.mass_kg)
    where = f"{job.mass_source}: the lightest pass ({p.source}) has {p.mass_kg:g} kg"
    if p.mass_kg < 0.99 * mv:
        return [f"{where}, less than the vehicle file's empty vehicle m_v = {mv:g} kg "
                f"({job.vehicle.source}); the masses contradict it"]
    if p.mass_kg > MASS_RATIO_WARN * mv:
        return [f"{where}, {p.mass_kg / mv:.3g} times the vehicle file's m_v = {mv:g} kg "
                f"({job.vehicle.source}): the masses contradict it (a unit or a digit wrong, or "
                f"masses added to m_v, which --added-mass or added_mass_kg gives?)"]
    return []


def _known_frequency_warnings(job) -> list[str]:
    """A known f1 against the passes' own fit (the robust estimator searching f1, the other
    known properties kept): said when the fit is significant and differs by more than
    :data:`FREQUENCY_MISMATCH_WARN`."""
    from estimator.robust import KAPPA, RobustEstimator

    veh = job.vehicle
    est = RobustEstimator(veh.stiffness_N_m, veh.damping_N_s_m, veh.span_m, band_m=job.band_m,
                          bridge_damping_ratio=veh.bridge_damping_ratio)
    res = robust_estimate(est, job)[0]
    b = res.bridge
    f_fit, known = b.get("frequency_hz"), veh.bridge_frequency_hz
    if f_fit is None or not b["z"] ** 2 >= KAPPA[b["searched"]]:
        return []
    if abs(f_fit / known - 1.0) > FREQUENCY_MISMATCH_WARN:
        return [f"the known bridge frequency {known:.4g} Hz disagrees with the passes' own fit, "
                f"{f_fit:.4g} Hz (significant: z = {b['z']:.3g}), by {100 * (known / f_fit - 1):+.0f} "
                f"%; it was used as given (drop --bridge-frequency / [bridge] frequency_hz to use "
                f"the fit)"]
    return []


def estimate(job, method: str = "auto", options: dict | None = None) -> FieldEstimate:
    """Estimate the profile from a checked :class:`scenarios.fielddata.FieldJob`.

    ``method``: ``"auto"`` or ``"robust"`` (:class:`estimator.robust.RobustEstimator`), or
    ``"paper"``; ``options``: the estimator's options from the command line (see ``_paper``
    and ``_robust``; those of the other estimator are ignored).
    """
    import numpy as np

    from estimator import iso8608

    if method not in ("auto", "robust", "paper"):
        raise ValueError(f"estimator must be auto, robust or paper; got {method!r}")
    options = dict(options or {})
    paper_keys = ("initial_displacement_m", "initial_velocity_m_s", "initial_roughness_m",
                  "integration_order", "start")
    if method == "paper":
        out = _paper(job, {k: v for k, v in options.items() if k in paper_keys})
    else:
        out = _robust(job, {k: v for k, v in options.items() if k not in paper_keys})
    x, rough = out["x"], out["roughness"]
    on = _on_bridge(x, job.vehicle.span_m)
    xb, rb = x[on], rough[on]
    nan = np.full(xb.size, np.nan)
    if out["lower"] is not None and out["upper"] is not None:
        lower, upper = out["lower"][on], out["upper"][on]
        parts = out.get("std_parts", {})
        uncertainty = {"available": True, "source": out["info"]["implementation"],
                       "confidence": out["info"].get("confidence"),
                       "parts_rms_m": {k: float(np.sqrt(np.mean(v[on] ** 2))) for k, v in parts.items()},
                       "parts_definition": "the band's standard uncertainty per sample is the "
                                           "root sum of squares of these parts (RMS over the "
                                           "bridge here): sensor noise, the bridge term, the "
                                           "vehicle's parameters, the timing",
                       "coverage": "not checked: --check-coverage N measures the band's coverage "
                                   "on N simulated sets of passes like these, vbi design --coverage N "
                                   "on the paper's case, vbi score against a reference profile"}
    else:
        lower, upper = nan, nan.copy()
        uncertainty = {"available": False,
                       "note": f"the {out['info']['name']} estimator provides no uncertainty band; "
                               f"lower and upper are NaN"}
    # the ISO fit wants uniform positions (a measured x column need not be) at full resolution
    xu = np.linspace(xb[0], xb[-1], xb.size)
    ru = out["psd_roughness"][on]
    if not np.allclose(xu, xb, rtol=0, atol=1e-9 * max(1.0, abs(xb[-1]))):
        ru = np.interp(xu, xb, ru)
    iso = iso8608.classify(xu, ru, band_m=job.band_m)
    consistency = dict(out["consistency"])
    consistency["pass_pairs"] = _pass_pairs(job, xb)
    warnings = ([w for p in job.passes for w in p.info.get("warnings", [])] + _input_warnings(job)
                + out["warnings"] + consistency_warnings(job, consistency["pass_pairs"], xb, method))
    curves = {name: np.asarray(v, float)[on] for name, v in out["curves"].items()}
    return FieldEstimate(x=xb, roughness=rb, lower=lower, upper=upper, estimator=out["info"],
                         uncertainty=uncertainty, consistency=consistency, iso=iso,
                         warnings=warnings, curves=curves, full=np.asarray(out["full"], float)[on])


# --------------------------------------------------------------------------------------------
# outputs

def profile_csv_text(result: FieldEstimate) -> str:
    """``x [m],roughness [m],lower [m],upper [m],roughness_full [m]``, floats by ``repr`` (exact
    round trip)."""
    full = result.roughness if result.full is None else result.full
    cols = [result.x, result.roughness, result.lower, result.upper, full]
    rows = zip(*(c.tolist() for c in cols))
    return "x [m],roughness [m],lower [m],upper [m],roughness_full [m]\n" + "".join(
        ",".join(map(repr, r)) + "\n" for r in rows)


def profile_erd_text(result: FieldEstimate) -> str:
    """The ``roughness`` column as an ERD profile (``scenarios.erd``), on a uniform grid over the
    bridge (linearly interpolated where measured positions are not uniform)."""
    import numpy as np

    from scenarios.erd import erd_text

    x, y = result.x, result.roughness
    xu = np.linspace(x[0], x[-1], x.size)
    if not np.allclose(xu, x, rtol=0, atol=1e-9 * max(1.0, abs(x[-1]))):
        y = np.interp(xu, x, y)
    return erd_text(xu, y, title=f"vbi estimate ({result.estimator['name']} estimator)")


def figure_png(result: FieldEstimate, title: str) -> bytes:
    """The profile (with its band) and its PSD with the ISO 8608 fit and class limits, as PNG.

    Built on ``matplotlib.figure.Figure`` without pyplot (pyplot alone costs about 0.4 s of
    start-up)."""
    import io

    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    from scenarios.roughness import ISO_CLASSES, iso_class_limits

    # fixed margins and title positions, plain tick labels, no minor ticks on the log y axis:
    # tight_layout and the log axes' mathtext labels would cost about a second of text layout
    fig = Figure(figsize=(8, 6.4))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.1, right=0.95, bottom=0.08, top=0.95, hspace=0.38)
    ax1, ax2 = fig.subplots(2, 1, gridspec_kw={"height_ratios": [1, 1.15]})
    ax1.plot(result.x, 1e3 * result.roughness, lw=0.8, color="tab:red", label="estimated R")
    if np.isfinite(result.lower).any():
        ax1.fill_between(result.x, 1e3 * result.lower, 1e3 * result.upper, color="tab:red",
                         alpha=0.2, lw=0, label="uncertainty band")
    ax1.set_xlabel("position on the bridge x [m]")
    ax1.set_ylabel("R [mm]")
    ax1.set_title(title, fontsize=10, y=1.0)
    ax1.grid(alpha=0.3)
    ax1.legend(fontsize=8, loc="upper right")
    iso = result.iso
    n = iso.n
    ax2.loglog(n, iso.psd, ".", ms=4, color="0.35", label="PSD of the estimate")
    nn = np.array([n[0], n[-1]])
    for i, c in enumerate(ISO_CLASSES):
        lo, hi = iso_class_limits(c)
        ax2.loglog(nn, hi * (nn / iso.n_ref) ** -2.0, lw=0.6, color="0.75")
        ax2.text(nn[-1], np.sqrt(max(lo, hi / 4) * hi) * (nn[-1] / iso.n_ref) ** -2.0, f" {c}",
                 fontsize=7, color="0.5", va="center")
    ax2.loglog(nn, iso.gd_n0_m3 * (nn / iso.n_ref) ** -2.0, color="tab:blue", lw=1.5,
               label=f"w = 2: Gd(n0) = {iso.gd_n0_m3 * 1e6:.3g}e-6 m³ -> class {iso.roughness_class}")
    if math.isfinite(iso.waviness):
        ax2.loglog(nn, iso.fit_gd_n0_m3 * (nn / iso.n_ref) ** -iso.waviness, "--", color="tab:orange",
                   lw=1.2, label=f"free fit: Gd(n0) = {iso.fit_gd_n0_m3 * 1e6:.3g}e-6 m³, "
                                 f"w = {iso.waviness:.2f}")
    lo_y = float(np.min(iso.psd[iso.psd > 0])) if np.any(iso.psd > 0) else 1e-12
    ax2.set_ylim(lo_y / 10, float(np.max(iso.psd)) * 10 if np.any(iso.psd > 0) else 1.0)
    ax2.set_xlabel("spatial frequency n [cycles/m]")
    ax2.set_ylabel("Gd(n) [m³]")
    ax2.set_title(f"ISO 8608 (paper Table 1 limits in grey), band {iso.band_m[0]:g}-"
                  f"{iso.band_m[1]:g} m", fontsize=10, y=1.0)
    ax2.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    # minor ticks at 2 and 5 times the decades only, labelled (each tick costs layout time)
    decades = range(math.floor(math.log10(n[0])) - 1, math.ceil(math.log10(n[-1])) + 1)
    ax2.xaxis.set_minor_locator(FixedLocator([k * 10.0 ** d for d in decades for k in (2, 5)]))
    ax2.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax2.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0e}"))   # no mathtext
    ax2.yaxis.set_minor_locator(NullLocator())
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8, loc="lower left")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, pil_kwargs={"compress_level": 1})    # fast zlib
    return buf.getvalue()


def _prepare_figure() -> None:
    """The figure helper's head start: matplotlib's imports and its font cache (a throwaway
    figure with text, drawn once)."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    import matplotlib.ticker  # noqa: F401

    fig = Figure(figsize=(1, 1))
    FigureCanvasAgg(fig)
    fig.text(0.5, 0.5, "x [m] ³")
    fig.savefig(io.BytesIO(), format="png", dpi=20)


def _draw_figure(payload) -> bytes:
    result, title = payload
    return figure_png(result, title)


def _prepare_recording() -> None:
    """The recording helper's head start: Rerun's imports."""
    import rerun  # noqa: F401
    import rerun.blueprint  # noqa: F401

    import viz.rerun  # noqa: F401


def _recording_bytes(kwargs) -> bytes:
    """``viz.rerun.save_estimate(**kwargs)`` into a private temporary folder, as bytes (the
    command writes every output itself, all or nothing)."""
    import tempfile

    from viz import rerun as vr

    with tempfile.TemporaryDirectory(prefix="vbi-estimate-") as tmp:
        return vr.save_estimate(Path(tmp) / "estimate.rrd", **kwargs).read_bytes()


def recording_arguments(result: FieldEstimate, job, summary: dict) -> dict:
    """The keyword arguments of ``viz.rerun.save_estimate`` for an estimate."""
    passes = [{"name": Path(p.source).name, "t": p.t - p.t[0], "x": p.x, "acc": p.acc,
               "mass_kg": p.mass_kg} for p in job.passes]
    return {"x": result.x, "roughness": result.roughness, "lower": result.lower,
            "upper": result.upper, "passes": passes, "summary": summary, "curves": result.curves}


def summary(job, result: FieldEstimate) -> dict:
    """The JSON summary (without the outputs section)."""
    import numpy as np

    passes = []
    for p in job.passes:
        info = {k: v for k, v in p.info.items() if k != "warnings"}
        info.update({"mass_kg": p.mass_kg, "samples": int(p.t.size),
                     "sampling_rate_hz": p.sampling_rate_hz, "speed_m_s": p.speed_m_s,
                     "x_range_m": [float(p.x[0]), float(p.x[-1])],
                     "positions_from": p.position_source})
        passes.append(info)
    lo, hi = job.band_m
    return {
        "command": "vbi estimate",
        "job": job.job_source,
        "vehicle": job.vehicle.to_dict(),
        "masses_from": job.mass_source,
        "passes": passes,
        "band_m": [lo, hi],
        "band_cycles_m": [1.0 / hi, 1.0 / lo],
        "estimator": result.estimator,
        "uncertainty": result.uncertainty,
        "profile": {"samples": int(result.x.size), "x_range_m": [float(result.x[0]), float(result.x[-1])],
                    "rms_m": float(np.std(result.roughness)),
                    "mean_m": float(result.roughness.mean())},
        "consistency": result.consistency,
        "iso8608": result.iso.to_dict(),
        "warnings": result.warnings,
    }


def coverage_check(job, result, n_cases: int, seed: int = 0) -> dict:
    """The robust estimator's band coverage on ``n_cases`` simulated sets of passes like the job's
    (``scenarios.mismatch.scenario_like`` and ``coverage_study``)."""
    import statistics

    from scenarios import mismatch

    if result.estimator.get("name") != "robust":
        raise ValueError("--check-coverage: the coverage check is for the robust estimator's band")
    if not (isinstance(n_cases, int) and 1 <= n_cases <= 1000):
        raise ValueError(f"--check-coverage must be an integer in [1, 1000]; got {n_cases!r}")
    if job.vehicle.model is not None:
        # its mismatch cases (k_v, c_v, delays, added mass) are the sprung mass's
        raise ValueError(f"--check-coverage simulates passes of the paper's sprung mass; "
                         f"{job.vehicle.source} describes a {job.vehicle.model.model} vehicle")
    b = result.estimator.get("bridge", {})
    known = job.vehicle.bridge_known()
    bridge = {"frequency_hz": known.get("frequency_hz", b.get("frequency_hz")),
              "mass_kg": known.get("mass_kg", b.get("mass_kg")),
              "damping_ratio": known.get("damping_ratio", b.get("damping_ratio"))}
    sc = mismatch.scenario_like(job, bridge)
    cases = mismatch.monte_carlo_cases(n_cases, seed)
    res = mismatch.coverage_study(cases, band_m=job.band_m, scenario=sc)
    return {"cases": n_cases, "coverage_pct": 100.0 * res["coverage"],
            "err2_band_mean_pct": 100.0 * statistics.fmean(c["err2_band"] for c in res["cases"]),
            "bridge_used": bridge,
            "how": "passes simulated (reference engine) with this job's vehicle, masses, speeds, "
                   "sampling rate and span, the bridge as known or identified (else the paper's "
                   "scaled to the span), ISO 8608 class C profiles, noise 0-5 % and the mismatches "
                   "of vbi design --coverage; the pooled fraction of the span's samples where the "
                   "band-limited truth lies inside the band"}


def _options(args) -> dict:
    """The estimators' options from the command line, checked (each error names its option)."""
    out = {}
    for name, key in (("acc_delay", "acc_delay_s"), ("damper_delay", "damper_delay_s")):
        value = getattr(args, name)
        if value is not None:
            if not (math.isfinite(value) and abs(value) < 1.0):
                raise ValueError(f"--{name.replace('_', '-')}: a delay of a fraction of a sample "
                                 f"to a few samples [s] (|delay| < 1 s); got {value!r}")
            out[key] = value
    if args.timing_std is not None:
        if not (math.isfinite(args.timing_std) and args.timing_std >= 0):
            raise ValueError(f"--timing-std must be a finite number >= 0 [s]; got {args.timing_std!r}")
        out["timing_std_s"] = args.timing_std
    out["vehicle_model"] = args.vehicle_model
    for name, key in (("initial_displacement", "initial_displacement_m"),
                      ("initial_velocity", "initial_velocity_m_s")):
        value = getattr(args, name)
        if value is not None:
            if not all(math.isfinite(v) for v in value):
                raise ValueError(f"--{name.replace('_', '-')} must be two finite numbers; got {value}")
            out[key] = tuple(value)
    if args.initial_roughness is not None:
        if not math.isfinite(args.initial_roughness):
            raise ValueError(f"--initial-roughness must be finite [m]; got {args.initial_roughness!r}")
        out["initial_roughness_m"] = args.initial_roughness
    order = args.integration_order
    if order != "auto":
        try:
            order = int(order)
        except ValueError:
            order = None
        if order is None or not 2 <= order <= 12:
            raise ValueError(f"--integration-order must be auto or an integer in [2, 12]; got "
                             f"{args.integration_order!r}")
    out["integration_order"] = order
    out["start"] = args.integration_start
    return out


def run(args) -> int:
    import json

    from scenarios import fielddata
    from scenarios.forked import Helper, HelperError
    from scenarios.report import format_table, plain

    units = {col: getattr(args, f"{col}_unit") for col in _UNIT_COLUMNS if getattr(args, f"{col}_unit")}
    names = {col: getattr(args, f"mat_{col}") for col in _UNIT_COLUMNS if getattr(args, f"mat_{col}")}
    options = fielddata.ReadOptions(units=units, mat_names=names, resample=args.resample,
                                    remove_gravity=args.remove_gravity)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: exists and is not a folder")
    files = {}
    outputs = {"profile_csv": str(out / "profile.csv"), "profile_erd": str(out / "profile.erd"),
               "summary_json": str(out / "summary.json"),
               "figure_png": None if args.no_figure else str(out / "profile.png"),
               "rerun_rrd": None if args.no_rerun else str(out / "estimate.rrd")}
    helpers = {}
    try:
        # the figure's and the recording's imports (~0.3 s each) run in helper processes while
        # the passes are read and the estimate is computed (see scenarios.forked; --serial: all
        # in this process); a bad input stops them unused
        if not args.no_figure:
            helpers["figure_png"] = Helper(_prepare_figure, _draw_figure, parallel=not args.serial)
        if not args.no_rerun:
            helpers["rerun_rrd"] = Helper(_prepare_recording, _recording_bytes,
                                          parallel=not args.serial)
        job = fielddata.load(args.passes, job=args.job, vehicle=args.vehicle, masses_kg=args.mass,
                             added_masses_kg=args.added_mass, speed_m_s=args.speed,
                             band_m=args.band, options=options)
        band = job.band_m
        job = fielddata.with_bridge_known(job, {
            "frequency_hz": ("--bridge-frequency", args.bridge_frequency),
            "damping_ratio": ("--bridge-damping", args.bridge_damping),
            "mass_kg": ("--bridge-mass", args.bridge_mass)})
        result = estimate(job, args.estimator, _options(args))
        if args.check_coverage:
            check = coverage_check(job, result, args.check_coverage)
            result.uncertainty["coverage_check"] = check
            result.uncertainty["coverage"] = (f"{check['coverage_pct']:.1f} % of the span's samples "
                                              f"on {check['cases']} simulated sets of passes like "
                                              f"these (coverage_check)")
        data = summary(job, result)
        files[out / "profile.csv"] = profile_csv_text(result)
        files[out / "profile.erd"] = profile_erd_text(result)
        if "figure_png" in helpers:
            title = (f"Estimated roughness ({result.estimator['name']} estimator), ISO 8608 class "
                     f"{result.iso.roughness_class}")
            helpers["figure_png"].submit((result, title))
        if "rerun_rrd" in helpers:
            helpers["rerun_rrd"].submit(recording_arguments(result, job, data))
        for key, helper in helpers.items():
            try:
                files[Path(outputs[key])] = helper.result()
            except HelperError as exc:
                raise HelperError(f"making {outputs[key]} failed (nothing was written): {exc}") from None
    finally:
        for helper in helpers.values():
            helper.cancel()
    outputs["drawn_by"] = {key: h.mode for key, h in helpers.items()}
    data["outputs"] = outputs
    text = json.dumps(plain(data), indent=2) + "\n"
    files[out / "summary.json"] = text
    if args.json:
        files[Path(args.json)] = text
    fielddata.write_files(files)

    iso = result.iso
    rows = [
        {"q": "estimator", "v": result.estimator["name"]},
        {"q": "passes", "v": ", ".join(f"{Path(p.source).name} ({p.mass_kg:g} kg)" for p in job.passes)},
        {"q": "band [m]", "v": f"{band[0]:g} - {band[1]:g}"},
        {"q": "profile samples on the bridge", "v": f"{result.x.size}"},
        {"q": "ISO 8608 class", "v": iso.roughness_class},
        {"q": "Gd(n0) at w = 2 [1e-6 m^3]", "v": f"{iso.gd_n0_m3 * 1e6:.4g}  (95 %: "
              f"{iso.gd_n0_interval_m3[0] * 1e6:.4g} - {iso.gd_n0_interval_m3[1] * 1e6:.4g})"},
        {"q": "class limits [1e-6 m^3]", "v": f"{iso.class_limits_m3[0] * 1e6:g} - {iso.class_limits_m3[1] * 1e6:g}"},
        {"q": "free fit Gd(n0) [1e-6 m^3], w", "v": f"{iso.fit_gd_n0_m3 * 1e6:.4g}, {iso.waviness:.3f}"},
    ]
    bridge = result.estimator.get("bridge")
    if isinstance(bridge, dict) and bridge.get("frequency_hz") is not None:
        known = job.vehicle.bridge_known()
        mass = bridge.get("mass_kg")
        rows.append({"q": "bridge f1 [Hz], damping, mass [t]", "v": (
            f"{bridge['frequency_hz']:.4g}, {bridge['damping_ratio']:.3g}, "
            f"{'-' if mass is None else f'{mass / 1e3:.4g}'}  (searched: {bridge['searched']}; "
            f"known: {', '.join(known) or 'none'}; scale used / fitted "
            f"{bridge['shrinkage'] if bridge['theta'] > 0 else float('nan'):.2f})")})
    ratio = result.consistency.get("bridge_term_off_to_on_ratio")
    if ratio is not None:
        rows.append({"q": "bridge term off/on bridge (consistency)", "v": f"{ratio:.3g}"})
    for pair in result.consistency["pass_pairs"]:
        rows.append({"q": f"acc correlation, passes {pair['passes'][0]}-{pair['passes'][1]}",
                     "v": f"{pair['acc_correlation']:.5f} (best at {pair['best_shift_m']:+.3f} m)"})
    rows.append({"q": "uncertainty band", "v": "yes" if result.uncertainty["available"] else "none (NaN)"})
    if "coverage_check" in result.uncertainty:
        rows.append({"q": "band coverage (--check-coverage)", "v": result.uncertainty["coverage"]})
    print(format_table(rows, [("q", "quantity", ""), ("v", "value", "")]))
    for w in result.warnings:
        print(f"warning: {w}")
    if iso.note:
        print(f"note: {iso.note}")
    print("wrote " + ", ".join(str(p) for p in files))
    return 0
