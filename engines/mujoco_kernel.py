"""The MuJoCo engine's coupling loop, compiled with numba (see ``engines.mujoco``).

:func:`couple` runs one pass: every step it reads the rod's state under the wheels, advances the
vehicle by the exact impulse of its springs and dampers, writes the contact forces, the explicit
damping and the bearings into ``qfrc_applied`` and calls MuJoCo's own ``mj_step`` through its C
entry point (``libmujoco``, via ctypes: numba calls it like any C function), so no Python runs
per step. It is the same arithmetic as the engine's earlier Python loop (the records agree to
rounding). The state arrays are MuJoCo's own buffers (``data.qpos``, ``data.qvel``,
``data.qfrc_applied``: numpy views of the ``mjData``), which ``mj_step`` updates in place.

Measured on the paper's case (issue 18): the Python loop took about 100 us a step besides
``mj_step``; this one about 1 us, so a pass costs what MuJoCo's steps cost.
"""

from __future__ import annotations

import ctypes
import os

import numpy as np

try:                                     # pragma: no cover - exercised by the import itself
    import numba
except ImportError:                      # pragma: no cover
    numba = None

__all__ = ["couple", "mj_step_function", "COMPILED"]

#: Whether :func:`couple` is numba-compiled.
COMPILED = numba is not None

#: Status codes of :func:`couple` (``diag[1]``).
OK, NON_FINITE, ENERGY, RUNAWAY = 0, 1, 2, 3


def mj_step_function():
    """``mj_step(const mjModel*, mjData*)`` of the loaded MuJoCo library, as a ctypes function
    (the shared library the ``mujoco`` package ships beside its bindings)."""
    import mujoco
    folder = os.path.dirname(mujoco.__file__)
    names = [f for f in os.listdir(folder) if f.startswith("libmujoco.so") or f.startswith("libmujoco.")
             and f.endswith((".dylib", ".dll"))]
    if not names:                        # pragma: no cover - every wheel ships it
        raise OSError(f"no libmujoco shared library beside {mujoco.__file__}")
    lib = ctypes.CDLL(os.path.join(folder, sorted(names)[-1]))
    fn = lib.mj_step
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    fn.restype = None
    return fn


def _jit(fn):
    if numba is None:                    # pragma: no cover
        return fn
    return numba.njit(cache=True, nogil=True)(fn)


@_jit
def couple(mj_step, model_ptr, data_ptr, n_steps, sub, beam_every, nb, iv, h,
           on, idx, wn, wdn, V, R, Rp, tau, r_rise, r_mean,
           solve_full, keep_full, solve_half, keep_half, Kt, M_inv, Mv, Kveh, Cveh, A, AtK, AtC,
           kc, cc, W, gravity_comp, damping, spring_dof, spring_k, damaged, damage_stiffness,
           Kb, Mb, e_scale, r_scale, idx_mid, n_mid,
           qpos, qvel, qfrc, vprev, U, Ud, Udd, Wc, Fo, Wb, mid, beam_q, diag):
    """Run one pass (see ``MujocoEngine._solve`` for the scheme); fill the outputs at every
    ``sub``-th step (the samples) and the rod's dofs at every ``beam_every``-th.

    ``diag`` gets [max energy / work, status, step, energy, work, |a.u - w| max]; status is
    ``OK``, or ``NON_FINITE``, ``ENERGY`` or ``RUNAWAY`` at that step (the pass stops there).
    """
    nd = iv.shape[0]
    nc = kc.shape[0]
    n_mid_pts = idx_mid.shape[0]
    u = np.empty(nd)
    v_in = np.empty(nd)
    v_out = np.empty(nd)
    ud = np.empty(nd)
    rhs = np.empty(nd)
    tmp = np.empty(nd)
    wb = np.zeros(nc)
    wbd = np.zeros(nc)
    w = np.empty(nc)
    wd = np.empty(nc)
    f_point = np.empty(nc)
    f_mean = np.empty(nc)
    Au = np.empty(nc)
    Aud = np.empty(nc)
    Avm = np.empty(nc)
    prev_on = np.zeros(nc, dtype=np.bool_)
    prev_F = np.zeros(nc)
    prev_u = np.zeros(nc)
    prev_step = np.zeros(nc, dtype=np.int64)
    work = 0.0
    energy_ratio = 0.0
    b_new = 1.0
    b_old = 0.0
    diag[1] = OK
    for n in range(n_steps + 1):
        for a in range(nd):
            u[a] = qpos[iv[a]]
            v_in[a] = qvel[iv[a]]
        for k in range(nc):
            if on[n, k]:
                sq = 0.0
                sv = 0.0
                sd = 0.0
                for c in range(4):
                    i = idx[n, k, c]
                    zq = qpos[i]
                    sq += wn[n, k, c] * zq
                    sv += wn[n, k, c] * (b_new * qvel[i] - b_old * vprev[i])
                    sd += wdn[n, k, c] * zq
                wb[k] = sq
                wbd[k] = sv + V[n, k] * sd
            else:
                wb[k] = 0.0
                wbd[k] = 0.0
        ta = tau[n]
        so = solve_half if n == 0 else solve_full
        ki = keep_half if n == 0 else keep_full
        for a in range(nd):
            acc = 0.0
            for b in range(nd):
                acc += ki[a, b] * v_in[b] - ta * Kt[a, b] * u[b]
            for k in range(nc):
                acc += AtK[a, k] * (ta * (wb[k] + r_mean[n, k])) + AtC[a, k] * (r_rise[n, k] + ta * wbd[k])
            rhs[a] = acc
        for a in range(nd):
            acc = 0.0
            for b in range(nd):
                acc += so[a, b] * rhs[b]
            v_out[a] = acc
        for a in range(nd):
            ud[a] = v_in[a] if n == 0 else 0.5 * (v_in[a] + v_out[a])
        for k in range(nc):
            w[k] = wb[k] + R[n, k]
            wd[k] = wbd[k] + V[n, k] * Rp[n, k]
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for a in range(nd):
                s0 += A[k, a] * u[a]
                s1 += A[k, a] * ud[a]
                s2 += A[k, a] * (0.5 * (v_in[a] + v_out[a]))
            Au[k] = s0
            Aud[k] = s1
            Avm[k] = s2
            f_point[k] = kc[k] * (s0 - w[k]) + cc[k] * (s1 - wd[k])
        for k in range(nc):                  # power of the last step's loads over the step
            if prev_on[k]:
                s0 = 0.0
                for c in range(4):
                    s0 += wn[prev_step[k], k, c] * qpos[idx[prev_step[k], k, c]]
                work += prev_F[k] * (s0 - prev_u[k])
        if n % sub == 0:
            j = n // sub
            for a in range(nd):
                U[j, a] = u[a]
                Ud[j, a] = ud[a]
            for a in range(nd):
                acc = 0.0
                for b in range(nd):
                    acc += -Kveh[a, b] * u[b] - Cveh[a, b] * ud[b]
                for k in range(nc):
                    acc -= A[k, a] * f_point[k]
                tmp[a] = acc
            for a in range(nd):
                acc = 0.0
                for b in range(nd):
                    acc += M_inv[a, b] * tmp[b]
                Udd[j, a] = acc
            for k in range(nc):
                Wc[j, k] = w[k]
                Fo[j, k] = f_point[k] - W[k]
                Wb[j, k] = wb[k]
            for p in range(n_mid_pts):
                acc = 0.0
                for c in range(4):
                    acc += n_mid[p, c] * qpos[idx_mid[p, c]]
                mid[j, p] = acc
            energy = 0.0
            for a in range(nb):
                energy += 0.5 * Mb[a] * qvel[a] * qvel[a]
                acc = 0.0
                for b in range(nb):
                    acc += Kb[a, b] * qpos[b]
                energy += 0.5 * qpos[a] * acc
            finite = np.isfinite(energy)
            for a in range(nd):
                finite = finite and np.isfinite(u[a]) and np.isfinite(v_out[a])
            runaway = 0.0
            for k in range(nc):
                runaway = max(runaway, abs(Au[k] - w[k]))
            diag[2] = n
            diag[3] = energy
            diag[4] = work
            diag[5] = runaway
            if not finite:
                diag[1] = NON_FINITE
                diag[0] = energy_ratio
                return
            if work > 1e-3 * e_scale:
                energy_ratio = max(energy_ratio, energy / work)
            if energy > 1.5 * max(work, 0.0) + 1e-3 * e_scale:
                diag[1] = ENERGY
                diag[0] = energy_ratio
                return
            if runaway > 1e3 * r_scale:
                diag[1] = RUNAWAY
                diag[0] = energy_ratio
                return
        if n % beam_every == 0:
            for a in range(nb):
                beam_q[n // beam_every, a] = qpos[a]
        if n == n_steps:
            break
        # the mean force of each contact over the step (its impulse / h), and on the body the
        # change of momentum that the springs and dampers make
        for k in range(nc):
            f_mean[k] = (kc[k] * (ta * (Au[k] - wb[k] - r_mean[n, k]))
                         + cc[k] * (ta * Avm[k] - r_rise[n, k] - ta * wbd[k])) / h
        for i in range(qfrc.shape[0]):
            qfrc[i] = 0.0
        for a in range(nd):
            acc = 0.0
            for b in range(nd):
                acc += Mv[a, b] * (v_out[b] - v_in[b])
            qfrc[iv[a]] = acc / h + gravity_comp[a]
        for k in range(nc):
            prev_on[k] = on[n, k]
            if on[n, k]:
                F = f_mean[k] - W[k]                 # the wheel's force on the deck
                for c in range(4):
                    qfrc[idx[n, k, c]] += wn[n, k, c] * F
                prev_F[k] = F
                prev_u[k] = wb[k]
                prev_step[k] = n
        for a in range(nb):                      # a M and the discrete integrator's excess h K
            acc = 0.0
            for b in range(nb):
                acc += damping[a, b] * qvel[b]
                if damaged:                      # the stiffness the damage took away
                    acc -= damage_stiffness[a, b] * qpos[b]
            qfrc[a] -= acc
        for s in range(spring_dof.shape[0]):     # the elastic bearings
            qfrc[spring_dof[s]] -= spring_k[s] * qpos[spring_dof[s]]
        for i in range(qvel.shape[0]):
            vprev[i] = qvel[i]
        if n == 0:
            b_new = 2.0
            b_old = 1.0
        else:
            b_new = 1.5
            b_old = 0.5
        mj_step(model_ptr, data_ptr)
    diag[0] = energy_ratio
