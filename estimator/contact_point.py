"""The contact-point response of a moving test vehicle (Yang et al.): the road under each wheel
from the vehicle's measured accelerations through its equation of motion, with its filtering.

Reference
---------
Y. B. Yang, B. Zhang, Y. Qian, Y. Wu, "Contact-point response for modal identification of
bridges by a moving test vehicle", International Journal of Structural Stability and Dynamics
18(5) (2018) 1850073: for a single-DOF test vehicle (mass m_v, spring k_v) the contact point's
response follows from the body's alone, u_c = u_v + (m_v / k_v) u_v'' (their equation of
motion m_v u_v'' + k_v (u_v - u_c) = 0 solved for u_c); later work of the group extends it to a
damped vehicle (c_v (u_v' - u_c') added) and to vehicles with an axle (the tyre force from the
inertia of body and axle). Their processing band-pass filters the vehicle's response before the
contact-point response is formed. Only the abstracts were reachable from here: what is
implemented is that physics, for any linear vehicle, as follows.

Method
------
1. The DOF accelerations u'' are the least-squares solution of S u'' = y over the channels
   (S the sensors' rows; every DOF must be measured), and u', u their integrals from rest
   (the suite's sixth-order quadrature, ``estimator.integrate``).
2. The contact forces follow from the equation of motion, M u'' + C u' + K u = -A^T f
   (least squares when A^T has more rows than contacts: the body rows are a consistency check).
3. Each contact's displacement w_k solves c_k w_k' + k_k w_k = k_k a_k . u + c_k a_k . u' - f_k
   (exponential quadrature; algebraic for an undamped tyre). For the paper's sprung mass this
   is w = u + (m u'' + c u') / k - (c / k) w', i.e. Yang's u_c with the damper.
4. Contacts behind the reference one are re-gridded by position (their own positions are the
   reference's plus the offset) and averaged with it where both cover the grid.
5. The filtering: a zero-phase Butterworth band-pass of order 4 (forward-backward, the suite's
   ``estimator.filters``) over the band's wavelengths widened by ``filter_margin`` at either end.
   It is applied to the contact displacement, not to the accelerations before they are
   integrated: measured on the paper's case (class C, seed 1, rigid bridge), a pre-filter of the
   accelerations to 0.33-60 Hz leaves a band-limited (0.5-10 m) error of 10 % after the
   double integration (the long wavelengths' residue at the filter's edges, amplified by
   1 / omega^2), while the unfiltered contact response is within 1e-6 of the true contact
   displacement. The default margin 10 costs 1.6e-3 against the scorer's own band (the same
   filter applied to the true profile).

With ``model="sprung_mass"`` the vehicle is read as its body on one suspension (the paper's
reading) and only the body channel is used: exact for the paper's vehicle, a model error for a
quarter car or a two-axle vehicle. The method has no noise model (``std`` NaN). On a bridge the
contact profile is R + u_b: the bridge's deflection under the wheel stays in the estimate.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .band import DEFAULT_BAND_M
from .filters import butter_bandpass_sos, sosfiltfilt
from .numerics import DEFAULT_ORDER, integrate
from .registry import Needs, NeedsNotMet, SinglePassMember, mean_on_grid, register
from .vehicle_model import LinearModel

__all__ = ["ContactPointResponse", "contact_displacements", "contact_response",
           "CombinedContactResponse", "combined_contact_response", "channel_noise",
           "SuspensionFit", "fit_suspension", "NOISE_FLOOR"]

#: The least noise a channel is credited with, as a fraction of its RMS (a 120 dB dynamic
#: range, beyond any accelerometer's). Noise-free records otherwise take their weights from
#: whatever model error the residual holds: at 1e-9, VBI-2D's truck with an unstated half-sample
#: damper delay, class A, got a body channel weighted 1e7 times an axle's and a bridge fit at
#: 2.100 Hz / 125 t (band err2 10.8 %); at 1e-6, 2.084 Hz and 0.78 %, as without the delay.
NOISE_FLOOR = 1e-6


def contact_displacements(model: LinearModel, channels: dict, sampling_rate_hz: float,
                          order: int = DEFAULT_ORDER) -> np.ndarray:
    """(n, n_contacts): each contact's displacement [m] from the channels' accelerations
    [m/s^2] (steps 2-4 of the module docstring), from rest."""
    return contact_response(model, channels, sampling_rate_hz, order)[0]


def _dof_motion(model, names, y, sampling_rate_hz, order):
    """(u'', u', u), each (n, n_dof): the DOFs' accelerations, the least-squares solution of
    S u'' = y over the channels ``names`` (columns of ``y``), and their integrals from rest."""
    udd = y @ np.linalg.pinv(model.sensor_matrix(list(names))).T
    dt = 1.0 / sampling_rate_hz
    ud = np.column_stack([integrate(udd[:, i], dt, order=order) for i in range(model.n_dof)])
    u = np.column_stack([integrate(ud[:, i], dt, order=order) for i in range(model.n_dof)])
    return udd, ud, u


def contact_response(model: LinearModel, channels: dict, sampling_rate_hz: float,
                     order: int = DEFAULT_ORDER) -> tuple:
    """(w, f), each (n, n_contacts): the contacts' displacements [m] and their spring-dampers'
    forces f_k [N] (the contact force on the deck is f_k minus the static wheel load), from
    rest (steps 1-3 of the module docstring)."""
    names = [c for c in model.sensors if c in channels]
    S = model.sensor_matrix(names)
    if np.linalg.matrix_rank(S) < model.n_dof:
        raise NeedsNotMet(f"the contact-point response needs every DOF's acceleration: the channels "
                         f"{names} measure {np.linalg.matrix_rank(S)} of the {model.n_dof} DOFs "
                         f"{list(model.dof_names)}")
    y = np.column_stack([channels[c] for c in names])
    udd, ud, u = _dof_motion(model, names, y, sampling_rate_hz, order)  # (n, n_dof) each
    dt = 1.0 / sampling_rate_hz
    inertia = udd @ model.M.T + ud @ model.C.T + u @ model.K.T           # (n, n_dof)
    f = -np.linalg.lstsq(model.A.T, inertia.T, rcond=None)[0].T           # (n, nc)
    au, aud = u @ model.A.T, ud @ model.A.T
    out = np.empty_like(f)
    for k in range(model.n_contacts):
        kk, ck = model.kc[k], model.cc[k]
        rhs = kk * au[:, k] + ck * aud[:, k] - f[:, k]
        out[:, k] = rhs / kk if ck == 0 else integrate(rhs / ck, dt, 0.0, decay=kk / ck, order=order)
    return out, f


@dataclasses.dataclass
class CombinedContactResponse:
    """The result of :func:`combined_contact_response`.

    Attributes
    ----------
    w, f : ndarray (n, n_contacts)
        The contacts' displacements [m] (the redundant channels' noise-weighted combination) and
        spring-damper forces [N] (from the rigid-body balance where it determines them).
    channels : tuple of str
        The channels used, in the order of ``noise_std``.
    noise_std : ndarray
        Each channel's white-noise standard deviation per sample [m/s^2]: as given, or estimated
        from the force-free rows' residual (see :func:`combined_contact_response`).
    noise_estimated : bool
    redundancy : int
        The force-free rows (0: no redundancy, ``w`` is :func:`contact_response`'s).
    """

    w: np.ndarray
    f: np.ndarray
    channels: tuple
    noise_std: np.ndarray
    noise_estimated: bool
    redundancy: int
    _model: object = dataclasses.field(repr=False, default=None)
    _sigma_a: object = dataclasses.field(repr=False, default=None)

    def noise_psd(self, omega) -> np.ndarray:
        """(len(omega), n_contacts): each contact displacement's noise spectrum per unit time
        step, var per sample of white noise filtered to circular frequency omega [rad/s] (0 at
        omega = 0 is replaced by the first positive value's)."""
        w = np.asarray(omega, dtype=float)
        Q, E = _contact_maps(self._model, w)
        Sa = self._sigma_a
        if self.redundancy:
            ESE = np.einsum("wrn,nm,wqm->wrq", E, Sa, E.conj())
            gain = np.einsum("nm,wrm->wnr", Sa, E.conj()) @ np.linalg.inv(ESE)
            post = Sa[None] - gain @ np.einsum("wrn,nm->wrm", E, Sa)
        else:
            post = np.broadcast_to(Sa, (w.size,) + Sa.shape)
        return np.real(np.einsum("wkn,wnm,wkm->wk", Q, post, Q.conj()))


def _contact_maps(model, omega):
    """Q (nw, nc, n): accelerations -> contact displacements, and E (nw, nr, n): accelerations ->
    the force-free rows' residual (M + C / s + K / s^2 on those rows), at s = i omega (omega > 0;
    a zero is replaced by the smallest positive one)."""
    w = np.asarray(omega, dtype=float).copy()
    pos = w[w > 0]
    w[w <= 0] = pos.min() if pos.size else 1e-6
    s = 1j * w[:, None, None]
    Z = model.M[None] + model.C[None] / s + model.K[None] / s ** 2          # (nw, n, n)
    AtP = np.linalg.pinv(model.A.T)                                         # (nc, n)
    tyre = (model.kc[None, :] + 1j * w[:, None] * model.cc[None, :])[:, :, None]
    Q = model.A[None] / s ** 2 + np.einsum("cn,wnm->wcm", AtP, Z) / tyre
    free = _force_free_rows(model)
    return Q, Z[:, free, :]


def _rigid_body_forces(model, udd, fallback):
    """The contact forces from the vehicle's rigid-body balance, f = -(N^T A^T)^+ N^T M u'',
    with N the motions that stretch none of its own springs and dampers (K N = C N = 0: heave,
    pitch): the accelerations alone, no integral (their integrated noise, a random walk in the
    forces, would drive the bridge term). ``fallback`` when those motions do not determine every
    contact's force."""
    KC = np.vstack([model.K, model.C])
    _, sv, vt = np.linalg.svd(KC)
    tol = 1e-9 * max(float(sv.max()) if sv.size else 0.0, 1.0)
    rank = int(np.count_nonzero(sv > tol))
    N = vt[rank:].T                                                          # (n, n_rigid)
    NA = N.T @ model.A.T                                                     # (n_rigid, nc)
    if N.shape[1] == 0 or np.linalg.matrix_rank(NA) < model.n_contacts:
        return fallback
    return -(np.linalg.pinv(NA) @ (N.T @ model.M @ udd.T)).T


def _force_free_rows(model):
    """The equation-of-motion rows no contact force enters (e.g. a body's heave and pitch)."""
    return [i for i in range(model.n_dof) if not np.any(model.A[:, i] != 0)]


def combined_contact_response(model: LinearModel, channels: dict, sampling_rate_hz: float,
                              order: int = DEFAULT_ORDER, noise_std=None,
                              min_frequency_hz: float = 1.0) -> CombinedContactResponse:
    """The contact displacements from redundant channels, each weighted by its noise.

    :func:`contact_response` reads every contact from its own axle's channel (the axle's
    equation of motion) and leaves the rest as a consistency check: the equation-of-motion
    rows no contact force enters (a body's heave and pitch) must vanish, r = E u'' = 0. With
    white channel noise of covariance Sigma the best linear estimate of the DOF accelerations
    given the channels and those rows is, frequency by frequency (a least-squares solution
    under a linear constraint),

        a* = a - Sigma_a E^H (E Sigma_a E^H)^-1 r,   Sigma_a = S^+ Sigma S^+^T,

    so the contacts become w* = w - Q Sigma_a E^H (E Sigma_a E^H)^-1 r, with Q the map from the
    DOFs' accelerations to the contacts' displacements. ``w`` and ``r`` are computed in time,
    from rest, as :func:`contact_response` does; only the correction, a zero-phase filter of
    the residual (noise alone for an exact model), is applied by FFT, so the record's ends
    leave no trace on it. Where the axle's own channel is noisier than what the body shows of
    the axle's motion (a quarter car's body below the wheel hop, 1 % noise on each channel's RMS:
    the band-limited noise 1.3 % of the profile from the axle, 0.02 % through the body), the
    body's reading takes over.

    Parameters
    ----------
    noise_std : sequence of float, optional
        The channels' noise standard deviations per sample [m/s^2] (in the order of
        ``channels``). Default: :func:`channel_noise` of this pass alone (give the estimate of
        several passes with the same sensors, as ``estimator.robust`` does: it is better).
    min_frequency_hz : float
        Below it the residual is dropped (the unknown initial state's drift; see
        :func:`channel_noise`).
    """
    names = tuple(c for c in model.sensors if c in channels)
    w, f = contact_response(model, channels, sampling_rate_hz, order)
    S = model.sensor_matrix(list(names))
    Sp = np.linalg.pinv(S)
    y = np.column_stack([np.asarray(channels[c], dtype=float) for c in names])
    f = _rigid_body_forces(model, y @ Sp.T, f)
    if noise_std is not None:
        sigma = np.asarray(noise_std, dtype=float).ravel()
        if sigma.shape != (len(names),) or not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
            raise ValueError(f"noise_std must hold one finite value >= 0 per channel {list(names)}; "
                             f"got {noise_std!r}")
    spec = _residual_spectrum(model, channels, sampling_rate_hz, order, min_frequency_hz)
    result = dict(channels=names, f=f, noise_estimated=noise_std is None,
                  redundancy=0 if spec is None else spec["R"].shape[1], _model=model)
    if spec is None:
        sigma = np.zeros(len(names)) if noise_std is None else sigma
        return CombinedContactResponse(w=w, noise_std=sigma,
                                       _sigma_a=Sp @ np.diag(sigma ** 2) @ Sp.T, **result)
    if noise_std is None:
        sigma = _whittle_noise([spec])
    var = np.maximum(sigma ** 2, (NOISE_FLOOR * np.sqrt(np.mean(y ** 2, axis=0))) ** 2 + 1e-300)
    Sa = Sp @ np.diag(var) @ Sp.T
    E, Q, R, omega = spec["E"], spec["Q"], spec["R"], spec["omega"]
    ESE = np.einsum("wrn,nm,wqm->wrq", E, Sa, E.conj())
    gain = np.einsum("nm,wrm->wnr", Sa, E.conj()) @ np.linalg.inv(ESE)        # (nw, n, nr)
    L = -np.einsum("wcn,wnr->wcr", Q, gain)                                  # (nw, nc, nr)
    L[omega < 2 * math.pi * spec["f_cut"]] = 0.0   # below every band (the high-passed residual)
    dw = np.fft.irfft(np.einsum("wcr,wr->wc", L, R), spec["nfft"], axis=0)[:w.shape[0]]
    return CombinedContactResponse(w=w + dw, noise_std=sigma, _sigma_a=Sa, **result)


def channel_noise(passes, sampling_rate_hz, order: int = DEFAULT_ORDER,
                  min_frequency_hz: float = 1.0) -> np.ndarray:
    """Each channel's white-noise standard deviation per sample [m/s^2], from the force-free
    rows' residual r of one or more passes with the same sensors (``passes``: (LinearModel,
    channels) pairs; ``sampling_rate_hz`` one rate or one per pass), in the order of the first
    model's channels; zeros where there is no redundancy.

    For an exact model r's noise is G n with G = E S^+ and n the channels' white noise, so r's
    cross-spectral matrix is S(omega) = sum_c sigma_c^2 g_c g_c^H. The sigma_c^2 maximize the
    Whittle likelihood of r's periodogram over every frequency from ``min_frequency_hz`` (below
    it, the unknown initial state's drift) to 0.8 times Nyquist, all passes together, by the
    multiplicative (EM) update sigma_c^2 <- sigma_c^2 sum g_c^H S^-1 P S^-1 g_c / sum g_c^H S^-1
    g_c, which keeps them positive. The cross-spectrum between rows tells channels apart whose
    powers alone cannot (a symmetric two-axle vehicle's front and rear axles: their noise enters
    the pitch row with opposite signs). Measured on VBI-2D's truck at 1 % noise on each channel's
    RMS: a band-averaged least squares on the rows' powers alone put both axles' noise at zero in
    one pass of ten (band err2 237 % instead of 0.8 %).
    """
    rates = np.broadcast_to(np.asarray(sampling_rate_hz, dtype=float), (len(passes),))
    specs = [_residual_spectrum(m, ch, float(fs), order, min_frequency_hz)
             for (m, ch), fs in zip(passes, rates)]
    specs = [sp for sp in specs if sp is not None]
    n_ch = len([c for c in passes[0][0].sensors if c in passes[0][1]])
    return _whittle_noise(specs) if specs else np.zeros(n_ch)


@dataclasses.dataclass
class SuspensionFit:
    """The result of :func:`fit_suspension`.

    Attributes
    ----------
    stiffness_scale, damping_scale : float
        The factors on the stated vehicle's own stiffness K and damping C (the tyres aside) that
        the passes support, after the prior (1 = as stated).
    fitted : ndarray (2,)
        The passes' own least-squares estimate (damping, stiffness), before the prior.
    std : ndarray (2,)
        Its standard errors (white-residual formula: a lower bound).
    rows : int
        Force-free equation-of-motion rows used per sample (0: nothing to fit from).
    """

    stiffness_scale: float
    damping_scale: float
    fitted: np.ndarray
    std: np.ndarray
    rows: int

    def apply(self, model: LinearModel) -> LinearModel:
        """``model`` with its own C and K scaled by the fitted factors."""
        return dataclasses.replace(model, C=model.C * self.damping_scale,
                                   K=model.K * self.stiffness_scale)


def fit_suspension(passes, sampling_rate_hz, order: int = DEFAULT_ORDER,
                   band_hz=(2.0, 30.0), prior_rel_std: float = 0.1) -> SuspensionFit:
    """The vehicle's own stiffness and damping, as factors on the stated ones, from the
    force-free rows of its equation of motion (a body's heave and pitch: no contact force enters
    them), over one or more passes with the same vehicle (``passes``: (LinearModel, channels)
    pairs, each pass's model with its added mass; ``sampling_rate_hz`` one rate or one per pass).

    On those rows M u'' + C u' + K u = 0 holds for every pass whatever the road and the bridge
    do, and it is linear in the factors: theta_c C u' + theta_k K u = -M u''. With u', u the
    integrals of the measured accelerations from rest (their unknown initial state a constant
    and a ramp), the three terms are detrended and band-passed alike to ``band_hz`` (a linear
    filter commutes with the equation), the record's first and last second left out, and the
    two factors solved by least squares over every row and pass, then combined with the prior
    N(1, ``prior_rel_std``^2) (the stated values). The mass matrix is taken as stated: it sets
    the scale (only C / M and K / M are identifiable from the rows, as for the sprung mass).
    Without a force-free row (the paper's sprung mass: its one row carries the contact force)
    the factors stay 1 and ``rows`` is 0.
    """
    rates = np.broadcast_to(np.asarray(sampling_rate_hz, dtype=float), (len(passes),))
    ys, Xs = [], []
    for (model, channels), fs in zip(passes, rates):
        free = _force_free_rows(model)
        names = [c for c in model.sensors if c in channels]
        y = np.column_stack([np.asarray(channels[c], dtype=float) for c in names])
        n = y.shape[0]
        edge = int(round(fs))
        if not free or n < 4 * edge + 64:
            continue
        dt = 1.0 / fs
        udd, ud, u = _dof_motion(model, names, y, fs, order)
        t = np.arange(n) * dt
        basis = np.column_stack([np.ones(n), t])
        ud = ud - ud.mean(axis=0)
        u = u - basis @ np.linalg.lstsq(basis, u, rcond=None)[0]
        hi = min(float(band_hz[1]), 0.4 * fs)
        sos = butter_bandpass_sos(4, float(band_hz[0]) / (0.5 * fs), hi / (0.5 * fs))
        pad = min(n - 1, int(3 * fs / float(band_hz[0])))
        terms = [sosfiltfilt(sos, z[:, free] - z[:, free].mean(axis=0), axis=0, padtype="odd",
                             padlen=pad)[edge:n - edge]
                 for z in (udd @ model.M.T, ud @ model.C.T, u @ model.K.T)]
        ys.append(-terms[0].ravel())
        Xs.append(np.column_stack([terms[1].ravel(), terms[2].ravel()]))
    if not ys:
        return SuspensionFit(1.0, 1.0, np.ones(2), np.full(2, np.inf), 0)
    y, X = np.concatenate(ys), np.concatenate(Xs)
    scale = np.sqrt(np.sum(X ** 2, axis=0))
    use = scale > 1e-12 * max(float(scale.max()), 1e-300)
    fitted, std = np.ones(2), np.full(2, np.inf)
    if np.any(use):
        Xu = X[:, use] / scale[use]
        coef, *_ = np.linalg.lstsq(Xu, y, rcond=None)
        resid = y - Xu @ coef
        dof = max(y.size - int(np.sum(use)), 1)
        cov = float(resid @ resid) / dof * np.linalg.pinv(Xu.T @ Xu)
        fitted[use] = coef / scale[use]
        std[use] = np.sqrt(np.diag(cov)) / scale[use]
    # the stated values as a prior: precision-weighted, so a factor the data hardly see stays 1
    wp = 1.0 / float(prior_rel_std) ** 2 if prior_rel_std > 0 else np.inf
    wd = np.where(np.isfinite(std) & (std > 0), 1.0 / np.maximum(std, 1e-300) ** 2, 0.0)
    post = np.ones(2) if not np.isfinite(wp) else (wd * fitted + wp) / (wd + wp)
    return SuspensionFit(stiffness_scale=float(post[1]), damping_scale=float(post[0]),
                         fitted=fitted, std=std, rows=len(_force_free_rows(passes[0][0])))


def _residual_spectrum(model, channels, sampling_rate_hz, order, min_frequency_hz):
    """r's FFT and the maps at its frequencies, or None without redundancy (or too short)."""
    names = tuple(c for c in model.sensors if c in channels)
    free = _force_free_rows(model)
    y = np.column_stack([np.asarray(channels[c], dtype=float) for c in names])
    n = y.shape[0]
    if not free or n < 64:
        return None
    Sp = np.linalg.pinv(model.sensor_matrix(list(names)))
    dt = 1.0 / sampling_rate_hz
    udd, ud, u = _dof_motion(model, names, y, sampling_rate_hz, order)
    r = (udd @ model.M.T + ud @ model.C.T + u @ model.K.T)[:, free]          # (n, nr)
    # the residual's noise integrated twice (K u) is a random walk: its FFT would leak it into
    # every band; high-passed below min_frequency_hz / 2 in time (zero phase), as the correction
    f_cut = 0.5 * min_frequency_hz
    sos = butter_bandpass_sos(4, f_cut / (0.5 * sampling_rate_hz), 0.99)
    r = sosfiltfilt(sos, r - r.mean(axis=0), axis=0, padtype="odd",
                    padlen=min(n - 1, int(3 * sampling_rate_hz / f_cut)))
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    omega = 2 * math.pi * np.fft.rfftfreq(nfft, dt)
    R = np.fft.rfft(r, nfft, axis=0)                                         # (nw, nr)
    Q, E = _contact_maps(model, omega)
    fit = (omega >= 2 * math.pi * min_frequency_hz) & (omega <= 0.8 * math.pi * sampling_rate_hz)
    return {"R": R, "E": E, "Q": Q, "omega": omega, "nfft": nfft, "n": n, "f_cut": f_cut,
            "G": (E @ Sp[None])[fit], "P_R": R[fit], "scale": np.sqrt(np.mean(y ** 2, axis=0))}


def _whittle_noise(specs, iterations: int = 200) -> np.ndarray:
    """The channels' noise std maximizing the Whittle likelihood of the residuals (see
    :func:`channel_noise`)."""
    G = np.concatenate([sp["G"] for sp in specs])                            # (nw, nr, nch)
    R = np.concatenate([sp["P_R"] / math.sqrt(sp["n"]) for sp in specs])     # (nw, nr)
    nw, nr, nch = G.shape
    B = np.real(np.einsum("wrc,wrc->wc", G.conj(), G))                       # |g_c|^2
    var = np.full(nch, float(np.sum(np.abs(R) ** 2)) / max(float(np.sum(B)), 1e-300))
    floor = (NOISE_FLOOR * np.max([sp["scale"] for sp in specs], axis=0)) ** 2 + 1e-300
    eye = np.eye(nr)
    for _ in range(iterations):
        S = np.einsum("wrc,c,wqc->wrq", G, var, G.conj())
        S = S + (1e-12 * np.real(np.trace(S, axis1=1, axis2=2)) + 1e-300)[:, None, None] * eye
        SG = np.linalg.solve(S, G)                                           # S^-1 g_c
        a = np.real(np.einsum("wrc,wrc->c", G.conj(), SG))
        b = np.sum(np.abs(np.einsum("wrc,wr->wc", SG.conj(), R)) ** 2, axis=0)
        new = np.maximum(var * b / np.maximum(a, 1e-300), floor)
        done = np.max(np.abs(new - var) / np.maximum(new, 1e-300)) < 1e-6
        var = new
        if done:
            break
    return np.sqrt(var)


@register
class ContactPointResponse(SinglePassMember):
    """The contact-point profile from one pass through the vehicle's equation of motion, after
    band-pass filtering (see the module docstring).

    Parameters
    ----------
    band_m : (float, float)
        The band the estimate is meant for [m].
    model : {"linear", "sprung_mass"}
        The full linear vehicle (every DOF's channel needed) or the body's sprung-mass reading.
    filter_margin : float or None
        The filter's band is ``band_m`` widened by this factor at either end (>= 1); None: no
        filter.
    passes : {"first", "mean"}
        See :class:`estimator.registry.SinglePassMember`.
    """

    name = "contact_point"
    reference = ("Y. B. Yang, B. Zhang, Y. Qian, Y. Wu, Contact-point response for modal "
                 "identification of bridges by a moving test vehicle, IJSSD 18(5) 1850073 (2018)")

    def __init__(self, band_m=DEFAULT_BAND_M, model: str = "linear", filter_margin=10.0,
                 passes: str = "first"):
        super().__init__(band_m, passes)
        if model not in ("linear", "sprung_mass"):
            raise ValueError(f"model must be 'linear' or 'sprung_mass'; got {model!r}")
        if filter_margin is not None and not (isinstance(filter_margin, (int, float))
                                              and math.isfinite(filter_margin) and filter_margin >= 1):
            raise ValueError(f"filter_margin must be a finite number >= 1 or None (no filter); "
                             f"got {filter_margin!r}")
        self.model = model
        self.filter_margin = None if filter_margin is None else float(filter_margin)

    @property
    def needs(self):
        linear = self.model == "linear"
        return Needs(passes=1, masses=self.passes == "mean",
                     channels="body+axles" if linear else "body",
                     vehicle="linear" if linear else "sprung_mass", bridge="none")

    def _estimate_pass(self, rec, j):
        veh = rec.model(j)
        if self.model == "sprung_mass":
            veh = LinearModel.sprung(*veh.sprung_mass())
            chans = {"body": rec.channels[j][rec.vehicle.primary]}
        else:
            chans = rec.channels[j]
        fs, v = rec.sampling_rate_hz, float(rec.speeds_m_s[j])
        w = contact_displacements(veh, chans, fs)
        x = rec.x[j]
        n = x.size
        series = [(x + veh.offsets_m[k], w[:, k], np.zeros(n)) for k in range(veh.n_contacts)]
        rough, _ = mean_on_grid(x, series)
        info = {}
        if self.filter_margin is not None:
            lo, hi = self.band_m
            dx = (x[-1] - x[0]) / (n - 1)
            nyq = 0.5 / dx
            n_lo = 1.0 / (hi * self.filter_margin) / nyq
            n_hi = min(self.filter_margin / lo / nyq, 0.99)
            rough = sosfiltfilt(butter_bandpass_sos(4, n_lo, n_hi), rough - np.mean(rough),
                                padtype="odd", padlen=min(n - 1, int(3 / (n_lo * nyq) / dx)))
            info["filter_band_m"] = (1.0 / (n_hi * nyq), 1.0 / (n_lo * nyq))
        return self._result(x, rough - np.mean(rough), None, **info)
