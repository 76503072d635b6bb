"""Resource bounds: the memory a run will take and the size of a sweep, estimated before anything
is allocated, and refused above a stated limit (overridable).

Before, a scenario at fs = 1 MHz asked numpy for 11 GiB in one array (and for more after it),
and a sweep axis ``range = [0, 1e8]`` or a 3000 x 3000 product spent a minute filling memory
before a MemoryError (issue 13). Now:

* :func:`run_memory_bytes` estimates a run's peak memory from its samples and the bridge's
  degrees of freedom, and :func:`check_run_memory` refuses a run above the limit
  (:data:`DEFAULT_MEMORY_GB` per run, or ``--memory-limit GB``, or the environment variable
  ``VBI_MEMORY_LIMIT_GB``), with the estimate in the message;
* a sweep's number of runs is computed exactly from its axes before they are expanded, and
  refused above :data:`DEFAULT_MAX_SWEEP_RUNS` (or ``--run-limit N``):
  :func:`scenarios.validate.count_product`.
"""

from __future__ import annotations

import math
import os

__all__ = ["ResourceLimit", "run_memory_bytes", "check_run_memory", "memory_limit_bytes",
           "DEFAULT_MEMORY_GB", "DEFAULT_MAX_SWEEP_RUNS", "BYTES_PER_SAMPLE_DOF", "BASE_BYTES",
           "reuse_freed_memory", "ALLOCATOR_ENV"]

#: Default memory limit of one run [GiB] (each worker of a sweep runs one at a time).
DEFAULT_MEMORY_GB = 4.0
#: Default largest number of runs in a sweep.
DEFAULT_MAX_SWEEP_RUNS = 200_000
#: Peak memory per sensor sample and bridge degree of freedom [bytes], measured on the reference
#: engine (both passes, records kept): 98 B at fs = 50 kHz and 25 elements, 97 B at 20 kHz and
#: 100 elements, 116 B at 5 kHz and 400 elements (peak RSS less the 145 MB of a 1 kHz run).
BYTES_PER_SAMPLE_DOF = 120
#: The interpreter, numpy, scipy and the suite, before any run [bytes] (measured: 145 MB).
BASE_BYTES = 150 * 2**20


class ResourceLimit(ValueError):
    """A run or sweep that would exceed a stated resource limit (the message has the estimate)."""


def memory_limit_bytes(limit_gb: float | None = None) -> int:
    """The limit [bytes]: ``limit_gb`` [GiB] if given, else ``VBI_MEMORY_LIMIT_GB``, else
    :data:`DEFAULT_MEMORY_GB`."""
    from .validate import number

    where = "--memory-limit"
    if limit_gb is None:
        text = os.environ.get("VBI_MEMORY_LIMIT_GB")
        if text is None:
            return int(DEFAULT_MEMORY_GB * 2**30)
        where = "VBI_MEMORY_LIMIT_GB"
        try:
            limit_gb = float(text)
        except ValueError:
            raise ResourceLimit(f"{where} must be a number of GiB; got {text!r}") from None
    return int(number(limit_gb, where, lo=0.01, hi=1e6, unit="GiB") * 2**30)


def _samples(scenario, pass_index: int) -> float:
    return scenario.pass_duration_s(pass_index) * scenario.sensor.sampling_rate_hz + 1


def run_memory_bytes(scenario) -> int:
    """Estimated peak memory [bytes] of one run of ``scenario``: every pass simulated and kept,
    then the estimate (:data:`BASE_BYTES` + :data:`BYTES_PER_SAMPLE_DOF` x samples x the bridge's
    2 (n_elements + 1) degrees of freedom, on the longest pass, for each pass)."""
    dofs = 2 * (scenario.bridge.n_elements + 1)
    samples = max(_samples(scenario, i) for i in range(len(scenario.passes)))
    per_pass = BYTES_PER_SAMPLE_DOF * samples * dofs / 2       # the measurement covers two passes
    total = BASE_BYTES + per_pass * len(scenario.passes)
    return int(total) if math.isfinite(total) else 2**62


def check_run_memory(scenario, limit_bytes: int | None = None, where: str = "the scenario") -> int:
    """Raise :class:`ResourceLimit` if :func:`run_memory_bytes` exceeds the limit; return the
    estimate."""
    limit = memory_limit_bytes() if limit_bytes is None else int(limit_bytes)
    need = run_memory_bytes(scenario)
    if need > limit:
        samples = max(_samples(scenario, i) for i in range(len(scenario.passes)))
        raise ResourceLimit(
            f"{where}: a run needs about {need / 2**30:.3g} GiB ({samples:,.0f} samples per pass at "
            f"{scenario.sensor.sampling_rate_hz:g} Hz, {scenario.bridge.n_elements} elements, "
            f"{len(scenario.passes)} passes), above the limit of {limit / 2**30:.3g} GiB; lower "
            f"the sampling rate or the elements, or raise the limit (--memory-limit GB or "
            f"VBI_MEMORY_LIMIT_GB)")
    return need


#: glibc allocator settings of the suite's own processes (``vbi`` and the sweep workers), as the
#: environment variables glibc reads at start-up (the form a child process is given): arrays up
#: to 32 MiB come from the heap, and up to 256 MiB of freed heap is kept for the next run.
ALLOCATOR_ENV = {"MALLOC_MMAP_THRESHOLD_": str(32 * 2**20), "MALLOC_TRIM_THRESHOLD_": str(256 * 2**20)}
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3          # glibc's mallopt parameters (malloc.h)
_allocator_tuned: bool | None = None


def reuse_freed_memory() -> bool:
    """Let this process's allocator keep freed memory for the next arrays (glibc only; once).

    Why: a pass allocates its records and the reference engine's states anew, a few MB, and
    glibc gives each array above its mmap threshold fresh pages from the kernel and returns them
    when freed, so every pass pays a page fault per 4 KiB it writes. On the 2-core VM of issue 18
    that was 1.2-1.9 ms of a 2-4 ms march, 5-6 ms of a 21 ms sweep run (measured with the
    equivalent environment variables: 21.1 -> 15.8 ms). With ``mallopt`` the thresholds of
    :data:`ALLOCATOR_ENV` hold instead; freed memory stays with the process (its resident size
    stays at its peak, at most the trim threshold above it), which a worker that runs one
    scenario after another reuses. Called by ``vbi`` and by every sweep worker, not on import:
    a program that imports the suite keeps its own allocator settings. Settings that the
    process was started with (the environment variables) are left as they are.

    Returns
    -------
    bool
        Whether the thresholds are set (False: not glibc, or the environment already sets them).
    """
    global _allocator_tuned
    if _allocator_tuned is not None:
        return _allocator_tuned
    _allocator_tuned = False
    if any(name in os.environ for name in ALLOCATOR_ENV):
        return False
    import ctypes
    import platform
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):                 # pragma: no cover - another libc
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    _allocator_tuned = bool(
        mallopt(_M_MMAP_THRESHOLD, int(ALLOCATOR_ENV["MALLOC_MMAP_THRESHOLD_"]))
        and mallopt(_M_TRIM_THRESHOLD, int(ALLOCATOR_ENV["MALLOC_TRIM_THRESHOLD_"])))
    return _allocator_tuned
