"""The ``vbi`` command line. Each sub-command lives in ``scenarios/commands/<name>.py`` with
``add_arguments(parser)`` and ``run(args) -> int``; only the chosen one is imported, so start-up
stays fast."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# The suite's linear algebra is many tiny products (modal steps, small least-squares fits), where
# a multi-threaded BLAS only adds start-up and contention: measured, `vbi estimate` with the robust
# estimator took 1.65 s with OpenBLAS's threads and 0.54 s with one. Sweeps parallelize across
# processes instead. A user's own setting of these variables wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

#: name -> (module, one-line help)
COMMANDS = {
    "reproduce": ("scenarios.commands.reproduce", "reproduce the paper's Table 4 and Figs. 4-6, 8-10"),
    "crosscheck": ("scenarios.commands.crosscheck", "compare every available engine on fixed scenarios"),
    "bench": ("scenarios.commands.bench", "print the speed figures (median of repeats)"),
    "study": ("scenarios.commands.study", "run a built-in assumption-violation study"),
    "sweep": ("scenarios.commands.sweep", "run a custom parameter sweep from a TOML file"),
    "benchmark": ("scenarios.commands.benchmark", "every registered estimator on the same cases, scored alike"),
    "estimate": ("scenarios.commands.estimate", "estimate a roughness profile from measured passes"),
    "simulate": ("scenarios.commands.simulate", "write a scenario's simulated passes as files"),
    "score": ("scenarios.commands.score", "score an estimate against a reference profile (and IRI)"),
    "design": ("scenarios.commands.design", "recommend the cheapest experiment for a target error"),
    "view": ("scenarios.commands.view", "open Rerun recordings in the viewer"),
}


def _top_parser() -> argparse.ArgumentParser:
    lines = "\n".join(f"  {name:<11} {text}" for name, (_, text) in COMMANDS.items())
    return argparse.ArgumentParser(
        prog="vbi", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Reference validation suite for drive-by bridge monitoring "
                    "(double-pass mass-addition roughness estimation).",
        epilog=f"commands:\n{lines}\n\n`vbi COMMAND --help` describes one command; "
               f"`vbi --version` prints the suite's version and its libraries'.")


#: The libraries whose versions decide the suite's numbers (``vbi --version`` prints them).
VERSIONED = ("numpy", "scipy", "exudyn", "mujoco", "rerun-sdk", "dask", "distributed", "matplotlib")


def versions() -> dict:
    """The suite's version and those of :data:`VERSIONED` (installed metadata; nothing imported,
    so it is instant and works where a library is broken). Missing packages map to None."""
    from importlib import metadata

    out = {}
    for name in ("vbi-suite", *VERSIONED):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _print_versions() -> None:
    import platform

    found = versions()
    print(f"vbi-suite {found.pop('vbi-suite') or '(not installed: run from a checkout)'}")
    for name, version in found.items():
        print(f"  {name:<11} {version or 'not installed'}")
    print(f"  {'python':<11} {platform.python_version()} ({platform.system()} {platform.machine()})")


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised in the main thread so that a command stops as on Ctrl-C: a
    sweep shuts its pool down and keeps its rows, files are written whole or not at all, and no
    process is left behind."""

    def __init__(self, signal_name: str):
        super().__init__(signal_name)
        self.signal_name = signal_name


def _terminate(signum, frame):
    import signal
    raise Terminated(signal.Signals(signum).name)


def _handle_termination() -> dict:
    """Install :func:`_terminate` for SIGTERM and SIGHUP; the previous handlers (to restore)."""
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {sig: signal.signal(sig, _terminate) for sig in (signal.SIGTERM, signal.SIGHUP)}


def main(argv=None) -> int:
    """Run ``vbi`` with ``argv`` (default ``sys.argv[1:]``); the exit status."""
    try:
        return _main(list(sys.argv[1:] if argv is None else argv))
    except BrokenPipeError:                  # the reader went away (`vbi ... | head`): not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())    # so the interpreter's final flush is silent
        return 0


def _main(argv: list) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        _top_parser().print_help()
        return 0 if argv else 2
    if argv[0] in ("-V", "--version", "versions"):
        _print_versions()
        return 0
    name = argv[0]
    if name not in COMMANDS:
        _top_parser().print_usage(sys.stderr)
        print(f"vbi: unknown command {name!r}; choose from {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    module_name, text = COMMANDS[name]
    from .resources import reuse_freed_memory
    reuse_freed_memory()                     # one pass after another reuses its memory
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name:
            print(f"vbi {name}: not built in this version", file=sys.stderr)
            return 2
        raise
    parser = argparse.ArgumentParser(prog=f"vbi {name}", description=text)
    module.add_arguments(parser)
    parser.add_argument("--force", action="store_true",
                        help="replace existing files that vbi did not write (never an input of "
                             "the command)")
    args = parser.parse_args(argv[1:])
    from scenarios.outputs import check_output, output_guard
    previous = _handle_termination()
    try:
        # every write obeys the output rules (scenarios.outputs): never over an input, never over
        # a file vbi did not write unless --force
        with output_guard(f"vbi {name}", force=args.force):
            if getattr(args, "json", None):
                check_output(args.json, "--json")      # before the work, not after it
            return int(module.run(args) or 0)
    except BrokenPipeError:
        raise
    except (ValueError, OSError) as exc:     # bad input, or a file that cannot be read/written
        print(f"vbi {name}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:         # Ctrl-C, SIGTERM, SIGHUP: no traceback
        how = getattr(exc, "signal_name", "SIGINT")
        print(f"vbi {name}: interrupted ({how}); nothing half-written was left", file=sys.stderr)
        return 128 + _signal_number(how)
    finally:
        import signal
        for sig, handler in previous.items():      # main() called as a function: as it was
            signal.signal(sig, handler)


def _signal_number(name: str) -> int:
    import signal
    return int(getattr(signal, name, signal.SIGINT))


if __name__ == "__main__":   # pragma: no cover
    sys.exit(main())
