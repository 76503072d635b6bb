"""The reference engine's time-stepping loop, compiled with numba (see ``engines.reference``).

One function, :func:`march`, runs the coupled Newmark recursion of one pass on plain arrays: the
bridge's modal trapezoidal step, the contact points' positions on the deck, the small linear
system of the contact forces, the vehicle's Newmark update and, with unilateral contact, the
wheels that lift off and land. Everything it needs is precomputed by the engine; nothing here
allocates per step. It is compiled once per machine (numba's ``cache=True`` keeps the machine
code beside this file, or under ``NUMBA_CACHE_DIR``); :data:`COMPILED` says whether numba is in
use, and ``march.py_func`` is the same code interpreted (for tests on short passes).

Speed (issue 18): the loops over the bridge's modes are written over contiguous rows (the modal
step as four rows G_00..G_11, the mode shapes under the contacts evaluated per step from the
Hermite shape functions and the 50 x 52 mode matrix, which stays in cache, instead of read
from a precomputed row per position) and compiled with ``fastmath`` reassociation and
contraction only (no finite-math assumption: a non-finite state still propagates to the
engine's check), so that LLVM vectorizes them: 0.15 us per internal step on the deck, half
the earlier scalar loop's; the records move by rounding only (1e-14 relative).
"""

from __future__ import annotations

import numpy as np

try:                                     # pragma: no cover - exercised by the import itself
    import numba
except ImportError:                      # pragma: no cover
    numba = None

__all__ = ["march", "COMPILED"]

#: Whether :func:`march` is numba-compiled (False: plain Python, correct but ~100 times slower).
COMPILED = numba is not None


def _jit(fn):
    if numba is None:                    # pragma: no cover
        fn.py_func = fn
        return fn
    return numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract", "nsz"})(fn)


@_jit
def _solve_small(lhs, rhs, out):
    """out = lhs^-1 rhs for a small dense system, Gaussian elimination with partial pivoting
    (lhs and rhs are overwritten); one or two unknowns in closed form."""
    n = rhs.shape[0]
    if n == 1:
        out[0] = rhs[0] / lhs[0, 0]
        return
    if n == 2:
        # Cramer's rule, forward stable for two unknowns (Higham, Accuracy and Stability of
        # Numerical Algorithms, 2002): every step of a two-axle vehicle, where the pivoted
        # elimination's branches and swaps were 18 % of a march off the deck
        a, b, c, d = lhs[0, 0], lhs[0, 1], lhs[1, 0], lhs[1, 1]
        inv_det = 1.0 / (a * d - b * c)
        r0, r1 = rhs[0], rhs[1]
        out[0] = (d * r0 - b * r1) * inv_det
        out[1] = (a * r1 - c * r0) * inv_det
        return
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(lhs[r, c]) > abs(lhs[p, c]):
                p = r
        if p != c:
            for k in range(n):
                lhs[c, k], lhs[p, k] = lhs[p, k], lhs[c, k]
            rhs[c], rhs[p] = rhs[p], rhs[c]
        for r in range(c + 1, n):
            fct = lhs[r, c] / lhs[c, c]
            for k in range(c, n):
                lhs[r, k] -= fct * lhs[c, k]
            rhs[r] -= fct * rhs[c]
    for c in range(n - 1, -1, -1):
        acc = rhs[c]
        for k in range(c + 1, n):
            acc -= lhs[c, k] * out[k]
        out[c] = acc / lhs[c, c]


@_jit
def march(sub, h, first_on, last_on, G, Hq, Hv, R, vRp, modes, elem, shp, row, conv_v,
          SC, SK, internal, Ac, SAt, base_lhs, kc, cc, W, relax_a, relax_b,
          unilateral, interaction, u, ud, udd, w, Y, fprev, phi_out, beam_every,
          U, Ud, Udd, Wc, Fo, Lo, Mo, Qb, Wb):
    """Run one pass; fill the output arrays at the sensor samples 1, 2, ... (row 0 is the
    initial state, filled by the caller).

    Parameters
    ----------
    sub : int
        Internal steps per sensor sample.
    h : float
        Internal step [s].
    first_on, last_on : int
        First and last step with a contact on the deck.
    G : ndarray (4, nm)
        The modal trapezoidal step y_{n+1} = G y_n + H (f_n + f_{n+1}), y = (q, q'): the rows
        are G_00, G_01, G_10, G_11 of every mode (one contiguous row each, so that the loops
        over the modes vectorize).
    Hq, Hv : ndarray (nm,)
        H's two rows (per mode).
    R, vRp : ndarray (n_steps + 1, nc)
        The road R(x_k) and v R'(x_k) under every contact at every step.
    modes : ndarray (2 (n_e + 1), nm)
        Mass-normalised mode shapes on the nodal DOFs (w_i, theta_i) of the beam.
    elem, shp : ndarray (rows,) of int, (rows, 8)
        For each position a contact takes on the deck: its element e and the Hermite shape
        functions N_1..N_4 and their x-derivatives at it, so that the mode shapes there are
        phi_m = sum_i N_i modes[2 e + i, m] and psi_m = sum_i N_i' modes[2 e + i, m] (evaluated
        here, per step: the 50-mode rows of every position would not stay in cache).
    row : ndarray (n_steps + 1, nc) of int
        The row of ``elem`` and ``shp`` of contact k at each step (-1: off the deck).
    conv_v : ndarray (n_steps + 1, nc)
        Each contact's speed v_k at each step, or 0 without the convective term.
    SC, SK, SAt, Ac, base_lhs : ndarray
        The vehicle's effective-matrix products S C, S K, S A^T, the coupling A and
        I + diag(k) (h^2/4) P + diag(c) (h/2) P with P = A S A^T (see ``engines.reference``).
    internal : bool
        Whether the vehicle has springs or dampers of its own (else S C = S K = 0).
    kc, cc, W, relax_a, relax_b : ndarray (nc,)
        Contact stiffness, damping, static load, and the flying contact point's relaxation.
    unilateral, interaction : bool
    u, ud, udd, w : ndarray
        The state at t = 0 (updated in place to the state at the end).
    Y, fprev : ndarray (2, nm)
        Bridge modal state and the previous step's H phi F (updated in place).
    phi_out : ndarray (n_o, nm)
        Mode-shape rows of the deck points whose displacement is recorded at every sample (the
        midspan, each span's middle).
    beam_every : int
        Every how many samples the modal displacements are kept (the beam's animation rate).
    U, Ud, Udd, Wc, Fo, Lo, Mo, Qb, Wb : ndarray
        Outputs per sample: DOF displacements, rates, accelerations (n, samples); contact
        displacements, forces, lift-off flags (nc, samples); the displacements at ``phi_out``
        (n_o, samples); the modal displacements at every ``beam_every``-th sample (rows, nm);
        the deck's displacement under each contact (nc, samples; 0 off the deck). The vehicle's
        and the contacts' channels are rows, so that a record's channels are contiguous; the
        modal states are not kept at every sample (megabytes written and never read).
    """
    nm = Hq.shape[0]
    nc = kc.shape[0]
    n = u.shape[0]
    n_out = U.shape[1]
    bh = h * h / 4.0
    gh = h / 2.0
    ut = np.empty(n)
    udt = np.empty(n)
    u0dd = np.zeros(n)
    u_new = np.empty(n)
    wp = np.empty(nc)
    wdp = np.empty(nc)
    wd = np.empty(nc)
    a_n = np.zeros((nc, nc))
    b_n = np.zeros((nc, nc))
    Au = np.empty(nc)
    Aud = np.empty(nc)
    lhs = np.empty((nc, nc))
    rhs = np.empty(nc)
    f = np.empty(nc)
    F = np.empty(nc)
    Fc = np.empty(nc)
    F0 = np.empty(nc)
    flying = np.zeros(nc, dtype=np.bool_)
    was_flying = np.zeros(nc, dtype=np.bool_)
    lifted = np.zeros(nc, dtype=np.bool_)
    e_rel = np.zeros(nc)
    ed_rel = np.zeros(nc)
    e_fly = np.empty(nc)
    e_start = np.empty(nc)
    ph = np.zeros((nc, nm))                      # mode shapes and slopes under the contacts
    hq = np.zeros((nc, nm))                      # Hq phi and Hv phi + v Hq psi per contact
    hv = np.zeros((nc, nm))
    deck = np.zeros(nc, dtype=np.bool_)          # contact k on the deck in this step's shapes
    Y0 = Y[0]
    Y1 = Y[1]
    fp0 = fprev[0]
    fp1 = fprev[1]
    g00 = G[0]
    g01 = G[1]
    g10 = G[2]
    g11 = G[3]
    load = np.zeros(nm)                          # sum_k phi(x_k) F_k per mode
    step = 0
    for j in range(1, n_out):
        for _ in range(sub):
            step += 1
            for a in range(n):
                ut[a] = u[a] + h * ud[a] + bh * udd[a]   # Newmark predictors of the vehicle
                udt[a] = ud[a] + gh * udd[a]
            for k in range(nc):
                wp[k] = R[step, k]
                wdp[k] = vRp[step, k]
                for jj in range(nc):
                    a_n[k, jj] = 0.0
                    b_n[k, jj] = 0.0
            i = -1
            if step >= first_on:                 # the bridge moves: trapezoidal modal step
                for m in range(nm):
                    q = Y0[m]
                    qd = Y1[m]
                    Y0[m] = g00[m] * q + g01[m] * qd + fp0[m]
                    Y1[m] = g10[m] * q + g11[m] * qd + fp1[m]
                    fp0[m] = 0.0
                    fp1[m] = 0.0
                if step <= last_on:
                    i = step
                    for k in range(nc):          # the mode shapes under contact k, the deck
                        rk = row[step, k]        # there and its response (one pass over the modes)
                        deck[k] = rk >= 0
                        if rk < 0:
                            continue
                        d0 = 2 * elem[rk]
                        n0, n1, n2, n3 = shp[rk, 0], shp[rk, 1], shp[rk, 2], shp[rk, 3]
                        s0, s1, s2, s3 = shp[rk, 4], shp[rk, 5], shp[rk, 6], shp[rk, 7]
                        cv = conv_v[step, k]
                        sw = 0.0
                        swd = 0.0
                        md0 = modes[d0]
                        md1 = modes[d0 + 1]
                        md2 = modes[d0 + 2]
                        md3 = modes[d0 + 3]
                        phk = ph[k]
                        hqk = hq[k]
                        hvk = hv[k]
                        for m in range(nm):
                            m0 = md0[m]
                            m1 = md1[m]
                            m2 = md2[m]
                            m3 = md3[m]
                            p = n0 * m0 + n1 * m1 + n2 * m2 + n3 * m3
                            s = s0 * m0 + s1 * m1 + s2 * m2 + s3 * m3
                            phk[m] = p
                            hqk[m] = p * Hq[m]
                            hvk[m] = p * Hv[m] + cv * s * Hq[m]
                            sw += p * Y0[m]
                            swd += p * Y1[m] + cv * s * Y0[m]
                        wp[k] += sw
                        wdp[k] += swd
                    for k in range(nc):          # the deck under contact k to a unit force at jj
                        if not deck[k]:
                            continue
                        for jj in range(nc):
                            if not deck[jj]:
                                continue
                            sa = 0.0
                            sb = 0.0
                            phj = ph[jj]
                            hqk = hq[k]
                            hvk = hv[k]
                            for m in range(nm):
                                pj = phj[m]
                                sa += hqk[m] * pj
                                sb += hvk[m] * pj
                            a_n[k, jj] = sa
                            b_n[k, jj] = sb
            if internal:
                for a in range(n):
                    acc = 0.0
                    for b in range(n):
                        acc += SC[a, b] * udt[b] + SK[a, b] * ut[b]
                    u0dd[a] = -acc
            for k in range(nc):
                s0 = 0.0
                s1 = 0.0
                s2 = 0.0
                for a in range(n):
                    s0 += Ac[k, a] * ut[a]
                    s1 += Ac[k, a] * udt[a]
                    s2 += Ac[k, a] * u0dd[a]
                Au[k] = s0 + bh * s2
                Aud[k] = s1 + gh * s2
                e_fly[k] = relax_a[k] * e_rel[k] + relax_b[k]   # a flying contact point
            # a wheel flying at the step's start may land in it, a wheel in contact may lift
            # off, once each (a wheel that lands and would pull at once flies on)
            for k in range(nc):
                was_flying[k] = flying[k]
                lifted[k] = False
            for _attempt in range(2 * nc + 1):
                for k in range(nc):
                    F0[k] = 0.0 if flying[k] else -W[k]
                for k in range(nc):
                    r = kc[k] * (Au[k] - wp[k]) + cc[k] * (Aud[k] - wdp[k])
                    for jj in range(nc):
                        r -= (kc[k] * a_n[k, jj] + cc[k] * b_n[k, jj]) * F0[jj]
                        coupled = interaction and not flying[jj]
                        lhs[k, jj] = base_lhs[k, jj] + (
                            (kc[k] * a_n[k, jj] + cc[k] * b_n[k, jj]) if coupled else 0.0)
                    rhs[k] = r
                    if flying[k]:                # a flying wheel's spring carries W
                        for jj in range(nc):
                            lhs[k, jj] = 1.0 if jj == k else 0.0
                        rhs[k] = W[k]
                _solve_small(lhs, rhs, f)
                for a in range(n):
                    acc = u0dd[a]
                    for k in range(nc):
                        acc -= SAt[a, k] * f[k]
                    udd[a] = acc
                    u_new[a] = ut[a] + bh * acc
                if not unilateral:
                    break
                changed = False
                for k in range(nc):
                    pos = 0.0
                    for a in range(n):
                        pos += Ac[k, a] * u_new[a]
                    if not flying[k] and not lifted[k] and -W[k] + f[k] > 0.0:   # would pull
                        prev = -w[k]
                        for a in range(n):
                            prev += Ac[k, a] * u[a]
                        e_start[k] = relax_a[k] * prev + relax_b[k]
                        e_fly[k] = e_start[k]
                        flying[k] = True
                        lifted[k] = True
                        changed = True
                    elif flying[k] and was_flying[k] and not lifted[k] and pos - e_fly[k] <= wp[k]:
                        flying[k] = False
                        changed = True
                if not changed:
                    break
            any_force = False
            for a in range(n):
                u[a] = u_new[a]
                ud[a] = udt[a] + gh * udd[a]
            for k in range(nc):
                Fc[k] = 0.0 if flying[k] else -W[k] + f[k]
                F[k] = 0.0 if flying[k] else ((-W[k] + f[k]) if interaction else -W[k])
                any_force = any_force or F[k] != 0.0
            if i >= 0 and any_force:
                for m in range(nm):
                    load[m] = 0.0
                for k in range(nc):
                    if deck[k]:
                        Fk = F[k]
                        for m in range(nm):
                            load[m] += ph[k, m] * Fk
                for m in range(nm):
                    fp0[m] = Hq[m] * load[m]
                    fp1[m] = Hv[m] * load[m]
                    Y0[m] += fp0[m]
                    Y1[m] += fp1[m]
                for k in range(nc):
                    sa = 0.0
                    sb = 0.0
                    for jj in range(nc):
                        sa += a_n[k, jj] * F[jj]
                        sb += b_n[k, jj] * F[jj]
                    w[k] = wp[k] + sa
                    wd[k] = wdp[k] + sb
            else:
                for k in range(nc):
                    w[k] = wp[k]
                    wd[k] = wdp[k]
            for k in range(nc):
                if flying[k]:
                    e_rel[k] = e_fly[k]
                    ed_rel[k] = (W[k] - kc[k] * e_fly[k]) / cc[k] if cc[k] > 0.0 else 0.0
                    pos = 0.0
                    vel = 0.0
                    for a in range(n):
                        pos += Ac[k, a] * u[a]
                        vel += Ac[k, a] * ud[a]
                    w[k] = pos - e_rel[k]
                    wd[k] = vel - ed_rel[k]
        for a in range(n):
            U[a, j] = u[a]
            Ud[a, j] = ud[a]
            Udd[a, j] = udd[a]
        for k in range(nc):
            Wc[k, j] = w[k]
            Fo[k, j] = Fc[k]
            Lo[k, j] = 1.0 if flying[k] else 0.0
        if step >= first_on:                     # (before, the bridge is at rest: zeros)
            for o in range(phi_out.shape[0]):
                acc = 0.0
                for m in range(nm):
                    acc += phi_out[o, m] * Y0[m]
                Mo[o, j] = acc
            if j % beam_every == 0:
                b = j // beam_every
                for m in range(nm):
                    Qb[b, m] = Y0[m]
        for k in range(nc):                      # the deck under each contact at the sample
            acc = 0.0
            if i >= 0 and deck[k]:
                for m in range(nm):
                    acc += ph[k, m] * Y0[m]
            Wb[k, j] = acc
