"""``vbi score ESTIMATE_DIR REFERENCE``: an estimate against a reference profile.

    vbi score results/estimate scenario.toml           # a simulated scenario's exact R(x)
    vbi score results/estimate reference.csv           # a measured profile: x [m], roughness [m]
    vbi score results/estimate reference.erd --reference-start 120.0

The rules (positions, band, window, metrics, IRI) are in :mod:`scenarios.scoring`; nothing is
written unless ``--json`` is given.
"""

from __future__ import annotations


def add_arguments(p):
    import argparse

    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument("estimate", metavar="ESTIMATE_DIR", help="a folder written by vbi estimate "
                   "(profile.csv and summary.json)")
    p.add_argument("reference", metavar="REFERENCE",
                   help="a scenario .toml (its exact roughness), a profile .csv (columns x and "
                        "roughness, units in brackets: m, cm, mm) or an .erd profile")
    p.add_argument("--reference-start", type=float, default=0.0, metavar="M",
                   help="where the bridge's left support is along the reference's x [m] "
                        "(default 0: the reference's x is from the left support)")
    p.add_argument("--json", metavar="PATH", help="also write the score as JSON here")
    p.epilog = """\
rules
  band     the estimate's own (summary.json band_m)
  window   the bridge span [0, L] alone: both profiles band-limited over it by the same
           operator (least-squares line removed, zero-phase Butterworth band-pass), so the
           score does not depend on the record's length or on where it ends; the estimate at
           full resolution (profile.csv roughness_full)
  metrics  err1 [m], err2 (paper eqs. 33-34) and RMS error over the span; coverage: the
           fraction of samples where the reference lies inside the estimate's band; where
           the reference covers the estimator's own window (a scenario does), the same for
           the estimate as written
  IRI      ASTM E1926 (golden car, 80 km/h) in m/km of both band-limited span profiles, the
           estimate's with its standard uncertainty from the band; the reference's also at
           full resolution
"""


def run(args) -> int:
    import math

    from scenarios import scoring
    from scenarios.report import format_table, write_json

    if not math.isfinite(args.reference_start):
        raise ValueError(f"--reference-start must be finite [m]; got {args.reference_start!r}")
    from scenarios.outputs import check_output, note_input

    est = scoring.load_estimate(args.estimate)        # notes its files as inputs
    note_input(args.reference)
    if args.json:                     # again, now that the inputs are known, before the work
        check_output(args.json, "--json")
    result = scoring.score(est, args.reference, args.reference_start)
    s = result["span"]
    pct = lambda v: "-" if v is None or v != v else f"{100 * v:.3f} %"        # noqa: E731
    rows = [
        {"q": "estimate", "v": f"{args.estimate} ({est['estimator']} estimator)"},
        {"q": "reference", "v": result["reference"]},
        {"q": "band [m], window", "v": f"{result['band_m'][0]:g} - {result['band_m'][1]:g}, span "
                                       f"{result['window']['from_m']:.4g} .. {result['window']['to_m']:.4g} m"},
        {"q": "err2 (span window)", "v": pct(s["err2"])},
        {"q": "err1 [m], RMS error [m]", "v": f"{s['err1_m']:.4g}, {s['rms_error_m']:.4g}"},
        {"q": "coverage of the band (span window)", "v": pct(s.get("coverage"))},
    ]
    w = result.get("estimate_window")
    if w:
        rows.append({"q": f"err2, coverage (estimator's window {w['from_m']:.4g} .. {w['to_m']:.4g} m)",
                     "v": f"{pct(w['err2'])}, {pct(w.get('coverage'))}"})
    iri = result["iri"]
    if "unavailable" in iri:
        rows.append({"q": "IRI", "v": f"unavailable: {iri['unavailable']}"})
    else:
        std = iri.get("estimate_std_m_km")
        rows.append({"q": "IRI estimate [m/km]", "v": f"{iri['estimate_m_km']:.4g}"
                     + (f" +- {std:.2g} (1 sd)" if std is not None else "")})
        rows.append({"q": "IRI reference [m/km] (band-limited, full band)",
                     "v": f"{iri['reference_m_km']:.4g}, {iri['reference_full_band_m_km']:.4g}"})
    print(format_table(rows, [("q", "quantity", ""), ("v", "value", "")]))
    if args.json:
        write_json(args.json, result)
    return 0
