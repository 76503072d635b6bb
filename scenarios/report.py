"""Tables, JSON/CSV output (atomic) and progress lines shared by the ``vbi`` commands."""

from __future__ import annotations

import csv
import io
import json
import math
import sys
import time

import numpy as np

from .files import atomic_write

__all__ = ["format_table", "plain", "write_json", "write_csv", "Progress", "rel_rms"]


def rel_rms(a, b) -> float:
    """Relative RMS difference sqrt(mean((a - b)^2)) / sqrt(mean(b^2)) of two equal-length series."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = min(a.size, b.size)
    if n == 0:
        raise ValueError("rel_rms needs non-empty series")
    a, b = a[:n], b[:n]
    denom = math.sqrt(float(np.mean(b * b)))
    return math.sqrt(float(np.mean((a - b) ** 2))) / denom if denom > 0 else float("inf")


def _fmt(value, spec):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if spec and isinstance(value, (int, float)):
        return format(value, spec)
    return str(value)


def format_table(rows: list[dict], columns: list[tuple]) -> str:
    """A plain-text table. ``columns`` holds (key, header, format spec) tuples."""
    cells = [[_fmt(r.get(key), spec) for key, _, spec in columns] for r in rows]
    heads = [h for _, h, _ in columns]
    widths = [max(len(h), *(len(c[i]) for c in cells)) if cells else len(h) for i, h in enumerate(heads)]
    line = "  ".join(h.rjust(w) for h, w in zip(heads, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells]
    return "\n".join(out)


def plain(obj):
    """JSON-ready plain data: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path, data) -> None:
    """Write ``data`` as JSON (NaN as null), atomically."""
    atomic_write(path, json.dumps(plain(data), indent=2) + "\n")


def write_csv(path, rows: list[dict]) -> None:
    """Write a list of flat dicts as CSV, atomically."""
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys)
    writer.writeheader()
    for r in rows:
        writer.writerow({k: plain(v) for k, v in r.items()})
    atomic_write(path, buf.getvalue())


class Progress:
    """One line per finished item on stderr: count, label, elapsed and estimated time left."""

    def __init__(self, total: int, stream=None):
        self.total = total
        self.done = 0
        self.failed = 0
        self.start = time.perf_counter()
        self.stream = stream or sys.stderr

    def step(self, label: str, failed: bool = False) -> None:
        self.done += 1
        self.failed += bool(failed)
        elapsed = time.perf_counter() - self.start
        left = elapsed / self.done * (self.total - self.done)
        fail = f", {self.failed} failed" if self.failed else ""
        print(f"[{self.done}/{self.total}{fail}] {label}  ({elapsed:.1f} s, ~{left:.1f} s left)",
              file=self.stream, flush=True)
