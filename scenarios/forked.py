"""Work that starts before its input exists: a forked helper process.

A command that ends with slow-to-import output (matplotlib for a figure, Rerun for a recording)
can start those imports in a helper process while it computes, then hand the helper its input::

    with Helper(prepare=import_matplotlib, finish=draw) as helper:
        result = compute()              # meanwhile the helper imports
        helper.submit(result)
        png = helper.result()           # the helper's return value (or its error, raised here)

The helper is a ``fork`` of this process (so it sees everything loaded so far and needs no
re-import of the project), started only where that is safe: on Linux, in a process with one
thread (``/proc/self/status``); Rust, BLAS or Python threads that hold a lock at the fork would
leave the child deadlocked. Everywhere else, and with ``parallel=False``, ``result()`` runs
``prepare`` and ``finish`` in this process, with the same result. The helper writes no files: it
returns its output (picklable), so what the command writes stays all or nothing.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import traceback

__all__ = ["Helper", "HelperError", "can_fork"]


class HelperError(RuntimeError):
    """The helper process failed; the message holds its exception and traceback."""


def can_fork() -> tuple[bool, str]:
    """Whether a helper may be forked here, and why not."""
    if not hasattr(os, "fork") or not sys.platform.startswith("linux"):
        return False, f"no safe fork on {sys.platform}"
    try:
        with open("/proc/self/status") as fh:
            threads = next(int(line.split()[1]) for line in fh if line.startswith("Threads:"))
    except (OSError, StopIteration, ValueError):
        return False, "the thread count is unknown (/proc/self/status)"
    if threads != 1:
        return False, f"{threads} threads in this process"
    return True, "forked"


class Helper:
    """``finish(payload)`` in a helper process that ran ``prepare()`` while we worked.

    Parameters
    ----------
    prepare : callable
        Called with no argument at once in the helper (e.g. imports); its result is ignored.
    finish : callable
        ``finish(payload)`` returns the helper's picklable result.
    parallel : bool
        False: no helper process; ``result()`` calls ``prepare()`` then ``finish(payload)``.

    Attributes
    ----------
    mode : str
        ``"forked"``, or ``"in this process: "`` and why.
    """

    def __init__(self, prepare, finish, *, parallel: bool = True):
        self._prepare, self._finish = prepare, finish
        self._pid = None
        self._payload = None
        self._submitted = False
        ok, why = can_fork() if parallel else (False, "asked (parallel=False)")
        self.mode = why if ok else f"in this process: {why}"
        if not ok:
            return
        to_child_r, to_child_w = os.pipe()
        from_child_r, from_child_w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:                                    # the helper: never returns
            os.close(to_child_w)
            os.close(from_child_r)
            self._child(to_child_r, from_child_w)
        os.close(to_child_r)
        os.close(from_child_w)
        self._pid, self._send, self._recv = pid, to_child_w, from_child_r

    def _child(self, recv_fd, send_fd):
        try:
            try:
                self._prepare()
                failed = None
            except BaseException as exc:                # reported once the payload arrives
                failed = (f"{type(exc).__name__}: {exc}", traceback.format_exc())
            try:
                with os.fdopen(recv_fd, "rb") as fh:
                    payload = pickle.load(fh)
            except EOFError:                            # cancelled: the parent closed the pipe
                os._exit(0)
            if failed is None:
                try:
                    out = ("ok", self._finish(payload))
                except BaseException as exc:
                    out = ("error", f"{type(exc).__name__}: {exc}", traceback.format_exc())
            else:
                out = ("error", *failed)
            with os.fdopen(send_fd, "wb") as fh:
                pickle.dump(out, fh, protocol=pickle.HIGHEST_PROTOCOL)
        finally:
            os._exit(0)

    def submit(self, payload) -> None:
        """Hand the helper its input (once)."""
        if self._submitted:
            raise RuntimeError("submit() was already called")
        self._submitted = True
        if self._pid is None:
            self._payload = payload
            return
        fd, self._send = self._send, None
        try:
            with os.fdopen(fd, "wb") as fh:
                pickle.dump(payload, fh, protocol=pickle.HIGHEST_PROTOCOL)
        except BrokenPipeError:          # the helper is gone; result() reports how it ended
            pass

    def result(self):
        """The helper's result; its exception is raised here as :class:`HelperError`."""
        if not self._submitted:
            raise RuntimeError("result() before submit()")
        if self._pid is None:
            self._prepare()
            return self._finish(self._payload)
        with os.fdopen(self._recv, "rb") as fh:
            self._recv = None
            data = fh.read()
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        if not data:
            how = (f"killed by {signal.Signals(os.WTERMSIG(status)).name}" if os.WIFSIGNALED(status)
                   else f"exit status {os.WEXITSTATUS(status)}")
            raise HelperError(f"the helper process ended without a result ({how})")
        out = pickle.loads(data)
        if out[0] != "ok":
            raise HelperError(f"{out[1]}\n--- in the helper process:\n{out[2]}")
        return out[1]

    def cancel(self) -> None:
        """Stop the helper (if any) and reap it; safe to call more than once."""
        for name in ("_send", "_recv"):
            fd = getattr(self, name, None)
            if fd is not None:
                os.close(fd)
                setattr(self, name, None)
        if self._pid is not None:
            try:
                os.kill(self._pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            os.waitpid(self._pid, 0)
            self._pid = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.cancel()
        return False
