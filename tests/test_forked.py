"""scenarios.forked: a helper process that imports while the parent computes."""

import os
import subprocess
import sys
import textwrap

import pytest

from scenarios.forked import Helper, HelperError, can_fork


def _double(payload):
    return {"pid": os.getpid(), "value": 2 * payload}


def test_serial_mode_runs_prepare_then_finish_here():
    calls = []
    h = Helper(lambda: calls.append("prepare"), lambda p: calls.append(p) or _double(p),
               parallel=False)
    assert h.mode == "in this process: asked (parallel=False)"
    h.submit(21)
    assert calls == []                                   # nothing before result()
    out = h.result()
    assert out == {"pid": os.getpid(), "value": 42} and calls == ["prepare", 21]


def test_misuse_is_refused():
    h = Helper(lambda: None, _double, parallel=False)
    with pytest.raises(RuntimeError, match="before submit"):
        h.result()
    h.submit(1)
    with pytest.raises(RuntimeError, match="already"):
        h.submit(2)


def test_no_fork_with_threads(monkeypatch):
    """A process with more than one thread never forks (a lock held by another thread would
    deadlock the child): the helper runs in this process instead."""
    import threading

    ev = threading.Event()
    t = threading.Thread(target=ev.wait)
    t.start()
    try:
        ok, why = can_fork()
        assert not ok
        assert "threads" in why if sys.platform.startswith("linux") else "fork" in why
        h = Helper(lambda: None, _double)
        h.submit(5)
        assert h.result() == {"pid": os.getpid(), "value": 10}
    finally:
        ev.set()
        t.join()


_CHILD_SCRIPT = textwrap.dedent('''
    import json, os, sys
    from scenarios.forked import Helper, HelperError, can_fork
    print(json.dumps({"can_fork": can_fork()}))
    state = {}
    def prepare():
        state["prepared_in"] = os.getpid()
    def finish(payload):
        if payload == "boom":
            raise ValueError("bad payload 'boom'")
        return {"pid": os.getpid(), "prepared_in": state.get("prepared_in"), "value": payload * 2}
    h = Helper(prepare, finish)
    h.submit(list(range(100000)))                 # larger than a pipe's buffer
    out = h.result()
    print(json.dumps({"mode": h.mode, "parent": os.getpid(), "pid": out["pid"],
                      "prepared_in": out["prepared_in"], "ok": out["value"] == list(range(100000)) * 2,
                      "parent_prepared": "prepared_in" in state}))
    h = Helper(prepare, finish)
    h.submit("boom")
    try:
        h.result()
    except HelperError as exc:
        print(json.dumps({"error": str(exc)}))
    h = Helper(lambda: 1 / 0, finish)
    h.submit(1)
    try:
        h.result()
    except HelperError as exc:
        print(json.dumps({"prepare_error": str(exc)}))
    import signal, time
    h = Helper(prepare, finish)
    os.kill(h._pid, signal.SIGKILL)                 # the helper dies before its input arrives
    time.sleep(0.2)
    h.submit(list(range(100000)))
    try:
        h.result()
    except HelperError as exc:
        print(json.dumps({"killed": str(exc)}))
    h = Helper(prepare, finish)
    pid = h._pid
    h.cancel()                                      # before submit: the child is reaped
    try:
        os.kill(pid, 0)
        alive = True
    except ProcessLookupError:
        alive = False
    print(json.dumps({"cancelled_alive": alive}))
''')


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the helper forks on Linux only")
def test_forked_helper_in_a_single_threaded_process():
    """In a fresh one-thread interpreter the helper really is another process: it ran prepare()
    itself (the parent did not), returns a result bigger than a pipe's buffer, and reports its
    exceptions; cancel() before submit() leaves no process behind."""
    import json

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", _CHILD_SCRIPT], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = [json.loads(line) for line in proc.stdout.splitlines()]
    assert lines[0]["can_fork"] == [True, "forked"]
    run = lines[1]
    assert run["mode"] == "forked" and run["ok"]
    assert run["pid"] != run["parent"] and run["prepared_in"] == run["pid"]
    assert not run["parent_prepared"]
    assert "ValueError: bad payload 'boom'" in lines[2]["error"]
    assert "ZeroDivisionError" in lines[3]["prepare_error"]
    assert "ended without a result (killed by SIGKILL)" in lines[4]["killed"]
    assert lines[5] == {"cancelled_alive": False}
