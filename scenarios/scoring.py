"""Scoring an estimate (``vbi estimate``'s folder) against a reference profile (``vbi score``).

The rules (README.md, "vbi score", says the same):

* **Positions**: the estimate's x is measured from the bridge's left support (profile.csv); a
  reference CSV or ERD profile is too, unless ``reference_start_m`` says where the left support
  is along the reference's own x (an ERD profile's x starts at 0 at its first sample). A
  scenario (TOML) reference is the scenario's R(x), exact at the estimate's positions.
* **Band**: the estimate's own band (summary.json, ``band_m``).
* **Window**: both profiles are band-limited over the bridge span [0, L] alone, by the same
  operator (``estimator.band_limit``: the least-squares line removed, then the zero-phase
  Butterworth band-pass), so the score depends neither on the record's length nor on where it
  ends (a window that ends at the bridge's end moves a band-limited profile by 14 % RMS over
  the span on the paper's case). The estimate enters at full resolution
  (profile.csv's ``roughness_full``: the robust estimator's profile before its band limit).
* **Metrics** over the span: err1 [m] and err2 [fraction] (paper eqs. 33-34), the RMS error,
  and the coverage: the fraction of samples where the reference lies within the estimate's band
  (its half-width about the span-band-limited estimate; the band is the estimator's for its own
  window, which it approximates here). Where the reference also covers the estimator's own
  window (summary.json, ``band_limited_over_m``), the same against the estimate as written
  (band-limited over that window) with the reference band-limited alike.
* **IRI** (``estimator.iri``, ASTM E1926, m/km) of both band-limited span profiles, the
  estimate's with its standard uncertainty from the band; for a finely sampled reference also
  its IRI at full resolution over the span (the band leaves out wavelengths the IRI weighs:
  compare the band-limited pair).
"""

from __future__ import annotations

import json
import math
import re
import statistics
from pathlib import Path

import numpy as np

__all__ = ["load_estimate", "reference_profile", "score", "REFERENCE_COLUMNS"]

#: Accepted column names of a reference profile CSV (first = canonical) and their units.
REFERENCE_COLUMNS = {
    "x": (("x", "position", "distance", "station"), {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "km": 1e3}),
    "roughness": (("roughness", "elevation", "height", "profile", "z", "r"),
                  {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "um": 1e-6}),
}

_CELL = re.compile(r"^\s*\"?\s*([^\[\]()\"]*?)\s*(?:[\[(]\s*([^\])]*?)\s*[\])])?\s*\"?\s*$")


def load_estimate(folder) -> dict:
    """profile.csv and summary.json of a ``vbi estimate`` folder: x, roughness, lower, upper,
    roughness_full (the estimate when the file predates that column), the band, the span, the
    estimator's window and confidence."""
    from .outputs import note_input

    folder = Path(folder)
    csv, js = folder / "profile.csv", folder / "summary.json"
    for f in (csv, js):
        if not f.is_file():
            raise FileNotFoundError(f"{folder}: no {f.name} (give a folder written by vbi estimate)")
        note_input(f)                  # never an output of this command (scenarios.outputs)
    header = csv.read_text().splitlines()[0].split(",")
    try:
        data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise ValueError(f"{csv}: not a profile written by vbi estimate ({exc})") from None
    if data.shape[1] < 4 or not header[0].startswith("x"):
        raise ValueError(f"{csv}: expected the columns x, roughness, lower, upper[, roughness_full]")
    summary = json.loads(js.read_text())
    try:
        band = tuple(float(b) for b in summary["band_m"])
        span = float(summary["vehicle"]["span_m"])
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"{js}: no band_m or vehicle.span_m (not a vbi estimate summary?)") from None
    est = summary.get("estimator", {})
    return {"x": data[:, 0], "roughness": data[:, 1], "lower": data[:, 2], "upper": data[:, 3],
            "full": data[:, 4] if data.shape[1] > 4 else data[:, 1],
            "full_available": data.shape[1] > 4, "band_m": band, "span_m": span,
            "window_m": est.get("band_limited_over_m"), "estimator": est.get("name"),
            "confidence": est.get("confidence") or 0.95, "folder": str(folder)}


def _read_reference_csv(path: Path):
    lines = [ln for ln in path.read_text(encoding="utf-8-sig").splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"{path}: empty (expected a header such as 'x [m],roughness [m]')")
    delim = next((d for d in (",", ";", "\t") if d in lines[0]), ",")
    cols, factors = {}, {}
    for j, cell in enumerate(lines[0].split(delim)):
        m = _CELL.match(cell)
        name, unit = (m.group(1).strip().lower(), (m.group(2) or "").strip()) if m else (cell.strip().lower(), "")
        for key, (names, units) in REFERENCE_COLUMNS.items():
            if name in names and key not in cols:
                if unit and unit not in units:
                    raise ValueError(f"{path}: column '{cell.strip()}': unit {unit!r}; choose from "
                                     f"{', '.join(units)}")
                cols[key], factors[key] = j, units.get(unit or "m")
    for key, (names, _) in REFERENCE_COLUMNS.items():
        if key not in cols:
            raise ValueError(f"{path}: no {key} column (the header names "
                             f"{lines[0].strip()!r}; accepted: {', '.join(names)})")
    try:
        rows = np.array([[float(c) for c in ln.split(delim)] for ln in lines[1:]])
    except ValueError:
        raise ValueError(f"{path}: every line after the header must hold numbers") from None
    if rows.ndim != 2 or rows.shape[0] < 4:
        raise ValueError(f"{path}: at least 4 samples needed")
    return rows[:, cols["x"]] * factors["x"], rows[:, cols["roughness"]] * factors["roughness"]


def reference_profile(path, x, reference_start_m: float = 0.0):
    """The reference R at positions ``x`` [m] from the left support: a scenario TOML (its exact
    roughness), a profile CSV or an ERD file (linear interpolation; it must cover ``x``).
    Returns (R at x, a description, a function R(x') for other positions or None)."""
    from .outputs import note_input

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such reference file")
    note_input(path)                   # any format (a .toml is noted by its reader too)
    suffix = path.suffix.lower()
    if suffix == ".toml":
        import scenarios

        sc = scenarios.load(path)
        return sc.roughness.height(x), f"scenario {sc.name!r} ({path})", sc.roughness.height
    if suffix == ".erd":
        from .erd import read_erd

        xr, yr = read_erd(path)
    elif suffix in (".csv", ".txt", ".tsv"):
        xr, yr = _read_reference_csv(path)
    else:
        raise ValueError(f"{path}: unknown reference type {suffix!r}; give a scenario .toml, a "
                         f"profile .csv or an .erd file")
    xr = xr - float(reference_start_m)
    if np.any(np.diff(xr) <= 0):
        raise ValueError(f"{path}: positions must increase")
    tol = 1e-6 * max(1.0, abs(x[-1]))
    if xr[0] > x[0] + tol or xr[-1] < x[-1] - tol:
        raise ValueError(f"{path}: covers x = {xr[0]:.4g} .. {xr[-1]:.4g} m from the left support "
                         f"(after --reference-start {reference_start_m:g} m), not the estimate's "
                         f"{x[0]:.4g} .. {x[-1]:.4g} m")
    fn = lambda q: np.interp(q, xr, yr, left=np.nan, right=np.nan)       # noqa: E731
    return fn(x), f"profile {path} ({xr.size} samples, every {np.median(np.diff(xr)):.4g} m)", fn


def _metrics(est, ref, lower=None, upper=None) -> dict:
    import estimator

    out = {"err1_m": estimator.err1(est, ref), "rms_error_m": float(np.sqrt(np.mean((est - ref) ** 2)))}
    out["err2"] = estimator.err2(est, ref) if np.any(ref) else float("nan")
    out["reference_rms_m"] = float(np.sqrt(np.mean(ref ** 2)))
    if lower is not None and np.all(np.isfinite(lower)):
        out["coverage"] = float(np.mean((ref >= lower) & (ref <= upper)))
    return out


def score(estimate: dict, reference_path, reference_start_m: float = 0.0) -> dict:
    """The score of a loaded estimate (:func:`load_estimate`) against a reference (module
    docstring for the rules)."""
    import estimator
    from estimator.iri import iri, iri_with_uncertainty

    x, band, span = estimate["x"], estimate["band_m"], estimate["span_m"]
    on = estimator.on_bridge(x + 1e-9, span + 2e-9)
    xs = x[on]
    ref, described, ref_fn = reference_profile(reference_path, xs, reference_start_m)
    if np.any(~np.isfinite(ref)):
        raise ValueError(f"{reference_path}: the reference does not cover the span")
    q = statistics.NormalDist().inv_cdf(0.5 + 0.5 * float(estimate["confidence"]))
    est_span = estimator.band_limit(xs, estimate["full"][on], band)
    ref_span = estimator.band_limit(xs, ref, band)
    half = 0.5 * (estimate["upper"] - estimate["lower"])[on]
    has_band = bool(np.all(np.isfinite(half)))
    span_metrics = _metrics(est_span, ref_span, est_span - half if has_band else None,
                            est_span + half if has_band else None)
    out = {"reference": described, "band_m": list(band), "span_m": span,
           "window": {"rule": "the bridge span [0, L] alone, the same band_limit for both",
                      "from_m": float(xs[0]), "to_m": float(xs[-1])},
           "estimate_input": ("roughness_full (before the estimator's band limit)"
                              if estimate["full_available"] else
                              "roughness (the file has no roughness_full column: a robust "
                              "estimate's band limit is applied twice)"),
           "span": span_metrics}
    # the estimator's own window, where the reference covers it
    window = estimate.get("window_m")
    if window and ref_fn is not None:
        dx = (xs[-1] - xs[0]) / (xs.size - 1)
        xw = np.arange(window[0], window[1] + 0.5 * dx, dx)
        rw = ref_fn(xw)
        if np.all(np.isfinite(rw)) and xw.size > 16:
            rwb = np.interp(xs, xw, estimator.band_limit(xw, rw, band))
            lo, hi = estimate["lower"][on], estimate["upper"][on]
            out["estimate_window"] = {"from_m": float(window[0]), "to_m": float(window[1]),
                                      **_metrics(estimate["roughness"][on], rwb,
                                                 lo if has_band else None, hi if has_band else None)}
    # IRI of the band-limited span profiles (and the reference's at full resolution)
    iri_out = {"definition": "ASTM E1926 quarter car at 80 km/h, m/km, over the span; both "
                             "profiles band-limited alike (the band leaves out wavelengths the "
                             "IRI weighs)"}
    try:
        if has_band:
            e = iri_with_uncertainty(xs, est_span, half / q, band)
            iri_out.update(estimate_m_km=e["iri_m_km"], estimate_std_m_km=e["std_m_km"])
        else:
            iri_out.update(estimate_m_km=iri(xs, est_span), estimate_std_m_km=None)
        iri_out["reference_m_km"] = iri(xs, ref_span)
        iri_out["reference_full_band_m_km"] = iri(xs, ref)
    except ValueError as exc:
        iri_out["unavailable"] = str(exc)
    out["iri"] = iri_out
    return out


def finite_or_none(v):
    return v if isinstance(v, (int, float)) and math.isfinite(v) else None
