"""The transparent reference engine: Hermite Euler-Bernoulli FE bridge + linear vehicle, in numpy.

Model (docs/design.md, "Physics conventions")
---------------------------------------------
* Bridge: Hermite cubic beam elements (per-element length, EI and mass per length), consistent
  mass, supports at nodes (rigid or elastic, vertical and rotational), no dead load. Rayleigh
  damping C = a M + b K fitted to the same ratio xi in the FE model's modes 1 and 2. The
  equations are written in the FE model's own (mass-normalised) modal coordinates, all modes
  kept: M -> I, K -> diag(w_j^2), C -> diag(a + b w_j^2). This is an exact change of variables of
  the FE equations, so the discrete Newmark solution is the same as in nodal coordinates, only
  cheaper.
* Vehicle: any ``engines.VehicleSystem`` (the paper's sprung mass, a quarter car, a two-axle
  vehicle, a general linear vehicle): M u'' + C u' + K u = -sum_k a_k f_k, with one massless
  contact point per wheel following w_k = u_b(x_k, t) + R(x_k) with the exact kinematics
  dw_k/dt = du_b/dt + v du_b/dx + v R'(x_k) (paper eq. 4 and 24; the middle term is
  switchable), the contact's spring-damper force f_k = k_k (a_k . u - w_k) + c_k (a_k . u' -
  dw_k/dt) and the force on the bridge (upward) F_k = -W_k + f_k (W_k the static wheel load; for
  the sprung mass this is paper eq. 6: F = -m g + f_s).
* Time integration: Newmark average acceleration on the fully coupled system. The time-varying
  coupling is solved exactly each step: the vehicle's Newmark equations are eliminated through
  its constant effective matrix (M + h/2 C + h^2/4 K)^-1, leaving one small linear system in the
  contact forces (one unknown per wheel, coupled through the bridge's response at every wheel
  to a force at every other): a Schur complement of the coupled effective matrix.
* Switches (``scenario.physics``): convective term on/off; interaction off = moving-force
  bridge (paper eq. 14: F_k = -W_k); unilateral contact per wheel (a wheel lifts off when its
  contact force would pull: its spring carries W_k, the massless contact point relaxes with
  k_k e + c_k de/dt = W_k, and contact resumes when it reaches the deck again).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy
import scipy.linalg

from .base import Engine, EngineError, Record, versions_of
from .problem import GRAVITY, BridgeSystem, rayleigh_coefficients
from .reference_kernel import march

__all__ = ["ReferenceEngine", "BeamModel", "hermite_shape", "GRAVITY"]


def hermite_shape(xi: np.ndarray, le: float):
    """Hermite cubic shape functions and their x-derivatives at local coordinates ``xi`` in [0, 1].

    Returns arrays of shape (len(xi), 4) for the DOFs (w_i, theta_i, w_j, theta_j).
    """
    xi = np.asarray(xi, dtype=float)[:, None]
    n = np.hstack([1 - 3 * xi**2 + 2 * xi**3, le * (xi - 2 * xi**2 + xi**3),
                   3 * xi**2 - 2 * xi**3, le * (-xi**2 + xi**3)])
    dn = np.hstack([(-6 * xi + 6 * xi**2) / le, 1 - 4 * xi + 3 * xi**2,
                    (6 * xi - 6 * xi**2) / le, -2 * xi + 3 * xi**2])
    return n, dn



class BeamModel:
    """The FE beam of a bridge: matrices, modes and interpolated mode shapes.

    Parameters
    ----------
    bridge : engines.BridgeSystem or scenarios.Bridge
        Elements and supports (a ``Bridge`` is the simply supported uniform beam).

    Attributes
    ----------
    stiffness, mass : ndarray
        K and M on the free DOFs (rigid supports' DOFs removed, elastic ones' springs added).
    omega : ndarray
        Natural circular frequencies [rad/s] of the FE model, ascending.
    modes : ndarray
        Mass-normalised mode shapes on all 2 (n_e + 1) nodal DOFs (zero rows where held).
    rayleigh_alpha, rayleigh_beta : float
        C = alpha M + beta K, fitted to ``damping_ratio`` in modes 1 and 2.
    """

    def __init__(self, bridge):
        if not isinstance(bridge, BridgeSystem):
            bridge = BridgeSystem.from_bridge(bridge)
        self.bridge = bridge
        self.span = bridge.span_m
        self.n_elements = ne = bridge.n_elements
        le = bridge.element_length_m
        self.le = float(le[0]) if np.ptp(le) == 0 else le
        self._node_x = bridge.node_x
        ei, mbar = bridge.element_EI_N_m2, bridge.element_mass_kg_m
        ndof = 2 * (ne + 1)
        K = np.zeros((ndof, ndof))
        M = np.zeros((ndof, ndof))
        for e in range(ne):              # assembly: once per model, a few dozen small blocks
            L = le[e]
            ke = ei[e] / L**3 * np.array([[12, 6 * L, -12, 6 * L],
                                          [6 * L, 4 * L**2, -6 * L, 2 * L**2],
                                          [-12, -6 * L, 12, -6 * L],
                                          [6 * L, 2 * L**2, -6 * L, 4 * L**2]])
            me = mbar[e] * L / 420 * np.array([[156, 22 * L, 54, -13 * L],
                                               [22 * L, 4 * L**2, 13 * L, -3 * L**2],
                                               [54, 13 * L, 156, -22 * L],
                                               [-13 * L, -3 * L**2, -22 * L, 4 * L**2]])
            s = slice(2 * e, 2 * e + 4)
            K[s, s] += ke
            M[s, s] += me
        held = []
        for xs, kv, kr in zip(bridge.support_x_m, bridge.support_vertical_N_m,
                              bridge.support_rotational_N_m_rad):
            node = int(np.argmin(np.abs(self._node_x - xs)))
            if abs(self._node_x[node] - xs) > 1e-9 * max(1.0, self.span):
                raise ValueError(f"a support at x = {xs} m is not at a node of the FE mesh")
            for dof, stiff in ((2 * node, kv), (2 * node + 1, kr)):
                if np.isinf(stiff):
                    held.append(dof)
                elif stiff > 0:
                    K[dof, dof] += stiff
        free = np.setdiff1d(np.arange(ndof), held)
        self.free_dofs = free
        self.stiffness = K[np.ix_(free, free)]
        self.mass = M[np.ix_(free, free)]
        lam, vec = scipy.linalg.eigh(self.stiffness, self.mass)
        if lam[0] <= 0:
            raise ValueError("the bridge has a rigid-body mode: its supports do not hold it")
        self.omega = np.sqrt(lam)
        self.modes = np.zeros((ndof, free.size))
        self.modes[free] = vec
        self.rayleigh_alpha, self.rayleigh_beta = rayleigh_coefficients(
            self.omega[0], self.omega[1], bridge.damping_ratio)
        #: modal damping 2 xi_j w_j = alpha + beta w_j^2 [1/s]
        self.modal_damping = self.rayleigh_alpha + self.rayleigh_beta * self.omega**2

    @property
    def node_x(self) -> np.ndarray:
        return self._node_x

    def shapes_at(self, x: np.ndarray):
        """Modal displacement and slope rows phi(x), psi(x) (shape x.shape + (n_modes,)).

        u_b(x) = phi(x) . q and du_b/dx = psi(x) . q; both are zero off the deck [0, span].
        """
        x = np.asarray(x, dtype=float)
        shape = x.shape
        x = x.reshape(-1)
        on = (x >= 0.0) & (x <= self.span)
        nodes = self._node_x
        e = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, self.n_elements - 1)
        le = np.asarray(self.bridge.element_length_m)[e]
        xi = np.clip((x - nodes[e]) / le, 0.0, 1.0)
        n, dn = hermite_shape(xi, le[:, None])
        dofs = 2 * e[:, None] + np.arange(4)[None, :]
        rows = self.modes[dofs]                               # (len(x), 4, n_modes)
        both = np.stack([n, dn], axis=1) @ rows               # (len(x), 2, n_modes)
        phi, psi = both[:, 0], both[:, 1]
        phi[~on] = 0.0
        psi[~on] = 0.0
        return phi.reshape(shape + (-1,)), psi.reshape(shape + (-1,))

    @functools.cached_property
    def midspan_shapes(self):
        """Mode-shape rows at the deck's middle (nm,) and at every span's middle (n_spans, nm)."""
        return (self.shapes_at(np.array([0.5 * self.span]))[0][0],
                self.shapes_at(self.bridge.span_midpoints_m)[0])

    @functools.cached_property
    def output_shapes(self) -> np.ndarray:
        """The rows of :attr:`midspan_shapes` stacked (1 + n_spans, nm), C-contiguous: the deck
        points whose displacement the march records at every sample."""
        mid, spans = self.midspan_shapes
        return np.ascontiguousarray(np.vstack([mid[None, :], spans]))

    def shape_functions_at(self, x: np.ndarray):
        """The element and the Hermite shape functions at deck positions ``x`` (1-D, in [0, span]).

        Returns ``(elem, shp)``: ``elem`` (len(x),) int64 and ``shp`` (len(x), 8), the shape
        functions N_1..N_4 and their x-derivatives, so that
        ``phi(x) = shp[:, :4] @ modes[2 e : 2 e + 4]`` (and ``psi`` with ``shp[:, 4:]``), as in
        :meth:`shapes_at` (the reference kernel evaluates them per step)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        nodes = self._node_x
        e = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, self.n_elements - 1)
        le = np.asarray(self.bridge.element_length_m)[e]
        xi = np.clip((x - nodes[e]) / le, 0.0, 1.0)
        n, dn = hermite_shape(xi, le[:, None])
        return e.astype(np.int64), np.ascontiguousarray(np.hstack([n, dn]))

    def nodal_displacements(self, q: np.ndarray) -> np.ndarray:
        """Vertical nodal displacements [m] for modal states ``q`` (shape (..., n_modes))."""
        return q @ self.modes[0::2].T


def _on_deck(grid: dict) -> dict:
    """``grid`` with ``on_deck`` = (first, last) step with a contact on the deck ((-1, -1): none)."""
    steps_on = np.flatnonzero((grid["row"] >= 0).any(axis=1))
    grid["on_deck"] = (int(steps_on[0]), int(steps_on[-1])) if steps_on.size else (-1, -1)
    return grid


class ReferenceEngine(Engine):
    """The numpy/scipy Hermite-FE reference engine (see the module docstring).

    Parameters
    ----------
    substeps : int
        Internal Newmark steps per sensor sample when the scenario leaves ``solver_step_s``
        unset (the step h of the coarse run when extrapolating).
    extrapolate : bool
        Run at h and h/2 and Richardson-extrapolate every continuous channel, which turns the
        O(h^2) Newmark error into O(h^4). The estimator's double integration amplifies slow
        acceleration errors about a hundredfold, so plain Newmark at h = 0.5 ms already costs
        about 1 % in err2 on the paper's case; extrapolated at h = 1 ms it costs < 0.01 %.
    beam_rate_hz : float
        Rate [Hz] of the nodal-displacement truth channel kept for visualization.
    """

    name = "reference"
    supports = frozenset({"convective_term", "interaction", "contact"})

    def __init__(self, substeps: int = 1, extrapolate: bool = True, beam_rate_hz: float = 100.0):
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1; got {substeps!r}")
        if not beam_rate_hz > 0:
            raise ValueError(f"beam_rate_hz must be > 0; got {beam_rate_hz!r}")
        self.substeps = substeps
        self.extrapolate = bool(extrapolate)
        self.beam_rate_hz = beam_rate_hz
        self._models: dict = {}
        self._steppers: dict = {}
        self._vehicle_steps: dict = {}
        self._geometries: list = []
        self._last_grid = None

    def versions(self) -> dict:
        return versions_of("numpy", "scipy")

    def model(self, bridge) -> BeamModel:
        """The (cached) FE model of ``bridge`` (a ``scenarios.Bridge``, or a problem)."""
        key = getattr(bridge, "bridge_key", bridge)
        if key not in self._models:
            if len(self._models) >= 32:          # bound the caches over long sweeps
                self._models.clear()
                self._steppers.clear()
            self._models[key] = BeamModel(getattr(bridge, "bridge", bridge))
        return self._models[key]

    def natural_frequencies_hz(self, scenario, count: int = 2) -> np.ndarray:
        return self.model(scenario.bridge).omega[:count] / (2 * math.pi)

    # ------------------------------------------------------------------ time stepping
    def _solve(self, problem) -> Record:
        sub = problem.substeps(self.substeps)
        plain = "Newmark average acceleration (trapezoidal, modal)"
        if not self.extrapolate:
            return self._record(problem, self._march(problem, sub, self._grid(problem, sub)), plain)
        grid = self._grid(problem, 2 * sub)
        fine = self._march(problem, 2 * sub, grid)
        if "coarse" not in grid:             # every other step (kept with the grid)
            geo = grid["geometry"]
            if "coarse" not in geo:
                geo["coarse"] = _on_deck({key: (np.ascontiguousarray(geo[key][::2])
                                                if key in ("x", "V", "row") else geo[key])
                                          for key in ("x", "V", "row", "elem", "shp")})
            grid["coarse"] = dict(geo["coarse"], R=np.ascontiguousarray(grid["R"][::2]),
                                  vRp=np.ascontiguousarray(grid["vRp"][::2]))
        coarse = self._march(problem, sub, grid["coarse"])
        if fine["lift_off"].any() or coarse["lift_off"].any():
            rec = self._record(problem, fine, plain)
            rec.meta["extrapolated"] = False     # the h^2 expansion does not hold across impacts
            rec.meta["note"] = "lift-off: Richardson extrapolation skipped, the fine run returned"
            return rec
        # Newmark's average-acceleration rule is symmetric: its global error expands in even
        # powers of h, so (4 y_{h/2} - y_h) / 3 removes the h^2 term (Richardson); every
        # channel of the record is linear in these states, so they are combined before it is
        # made. In place: the modal states (samples x all modes) are megabytes, and temporaries
        # of them cost as much as the coarse march
        states = dict(fine)
        for key, val in fine.items():
            if key not in ("lift_off", "contact_x", "h"):
                val *= 4.0
                val -= coarse[key]
                val /= 3.0
        states["h"] = coarse["h"]
        rec = self._record(problem, states, plain + f", Richardson-extrapolated from steps h and "
                                                   f"h/2 (h = {coarse['h']:.3g} s)")
        rec.meta["extrapolated"] = True
        return rec

    def _grid(self, problem, sub: int) -> dict:
        """Contact positions, roughness and the Hermite shape functions at every internal step.

        The last grid is kept: a run's passes share their road and positions (the same speed,
        another mass), so the second pass reuses the first's (``_grid_key``). The positions and
        shape functions (:meth:`_geometry`) do not depend on the road: a sweep's runs over other
        profiles share them."""
        key = self._grid_key(problem, sub)
        cached = self._last_grid
        if cached is not None and cached[0] is problem.roughness and cached[1] == key:
            return cached[2]
        geo = self._geometry(problem, sub, key)
        R, Rp = (v[geo["row_of"]] for v in problem.roughness.height_and_slope(geo["x_rows"]))
        grid = {"x": geo["x"], "R": np.ascontiguousarray(R), "V": geo["V"],
                "vRp": np.ascontiguousarray(geo["V"] * Rp), "row": geo["row"],
                "elem": geo["elem"], "shp": geo["shp"], "on_deck": geo["on_deck"],
                "geometry": geo}
        self._last_grid = (problem.roughness, key, grid)
        return grid

    def _geometry(self, problem, sub: int, key: tuple) -> dict:
        """The road-independent part of :meth:`_grid`, kept for the last few keys and shared by
        every run on that grid (nothing writes to it: the march only reads its inputs; arrays
        are not flagged read-only, which would give numba a second signature to compile)."""
        for k, geo in self._geometries:
            if k == key:
                return geo
        beam = self.model(problem)
        t = problem.step_times(sub)
        x_rows, row_of = problem.contact_rows(t)
        # the shape functions only where a contact is on the deck: row -1 elsewhere
        deck = np.flatnonzero((x_rows >= 0.0) & (x_rows <= beam.span))
        elem, shp = beam.shape_functions_at(x_rows[deck])
        deck_row = np.full(x_rows.size, -1, dtype=np.int64)
        deck_row[deck] = np.arange(deck.size)
        geo = _on_deck({"x_rows": x_rows, "row_of": row_of, "x": x_rows[row_of],
                        "V": problem.contact_speed(t), "row": np.ascontiguousarray(deck_row[row_of]),
                        "elem": elem, "shp": shp})
        self._geometries = [(key, geo)] + self._geometries[:3]
        return geo

    @staticmethod
    def _grid_key(problem, sub: int) -> tuple:
        """What a grid depends on besides the roughness object (compared by identity)."""
        return (sub, problem.bridge_key, problem.trajectories, problem.contact_vehicle,
                tuple(problem.vehicle.contact_offsets_m.tolist()), problem.end_m,
                problem.sampling_rate_hz)

    def _stepper(self, problem, h: float):
        """The bridge's modal trapezoidal step at ``h`` (cached per bridge and step).

        Per mode j: q'' + d_j q' + w_j^2 q = sum_k phi_j(x_k) F_k. Newmark's average
        acceleration is the trapezoidal rule on y = (q, q'): y_{n+1} = G y_n + H (f_n + f_{n+1});
        returns G as its rows G_00, G_01, G_10, G_11 (4, nm) and H's two rows Hq, Hv (nm,)."""
        key = (problem.bridge_key, h)
        if key not in self._steppers:
            beam = self.model(problem)
            nm = beam.omega.size
            A = np.zeros((nm, 2, 2))
            A[:, 0, 1] = 1.0
            A[:, 1, 0] = -beam.omega**2
            A[:, 1, 1] = -beam.modal_damping
            I2 = np.eye(2)
            lhs = I2 - 0.5 * h * A
            G = np.linalg.solve(lhs, I2 + 0.5 * h * A)              # (nm, 2, 2)
            H = np.linalg.solve(lhs, np.broadcast_to([[0.0], [0.5 * h]], (nm, 2, 1)))[:, :, 0]
            G4 = np.ascontiguousarray(G.reshape(nm, 4).T)        # rows G_00, G_01, G_10, G_11
            self._steppers[key] = (G4, np.ascontiguousarray(H[:, 0]),
                                   np.ascontiguousarray(H[:, 1]))
        return self._steppers[key]

    def _march(self, problem, sub: int, grid: dict) -> dict:
        """One Newmark run at ``sub`` internal steps per sensor sample, on ``grid``: the states
        at the samples (DOFs, contacts, modal displacements; :meth:`_record` makes the record)."""
        beam = self.model(problem)
        veh = problem.vehicle
        g = problem.gravity
        phys = problem.physics
        t_sensor = problem.sample_times()
        h = 1.0 / problem.sampling_rate_hz / sub
        n_steps = (t_sensor.size - 1) * sub
        x, R = grid["x"], grid["R"]
        nc = x.shape[1]
        row = grid["row"]
        first_on, last_on = grid["on_deck"]
        if first_on < 0:                                           # no contact on the deck
            first_on = n_steps + 1
        nm = beam.omega.size

        G, Hq, Hv = self._stepper(problem, h)
        V = grid["V"]
        conv_v = V if phys.convective_term else np.zeros_like(V)

        vs = self._vehicle_step(veh, h, g)
        Mv, Cv, Kv = veh.mass, veh.damping, veh.stiffness
        Ac, kc, cc, W = vs["A"], vs["k"], vs["c"], vs["W"]
        vRp = grid["vRp"]

        Y = np.zeros((2, nm))                          # bridge modal (q, q'), at rest
        fprev = np.zeros((2, nm))                      # H phi F of the previous step
        u = problem.static_state()                     # static equilibrium over R(x0), at rest
        ud = np.zeros(veh.n_dof)
        w, wd = R[0].copy(), vRp[0].copy()
        f = kc * (Ac @ u - w) + cc * (Ac @ ud - wd)
        udd = np.linalg.solve(Mv, -Cv @ ud - Kv @ u - Ac.T @ f)
        F = -W + f if phys.interaction else -W
        if first_on == 0:
            on0 = row[0] >= 0
            phi0 = np.zeros((nc, nm))
            phi0[on0] = beam.shapes_at(x[0][on0])[0]
            fprev = np.ascontiguousarray(np.stack([Hq, Hv]) * (F @ phi0))
        n_out = t_sensor.size
        # the vehicle's and the contacts' channels as rows (samples along the row); the march
        # writes every sample after the first, so they are not zeroed first
        U, Ud, Udd = (np.empty((veh.n_dof, n_out)) for _ in range(3))
        Wc, Fo, Lo, Wb = (np.empty((nc, n_out)) for _ in range(4))
        U[:, 0], Ud[:, 0], Udd[:, 0], Wc[:, 0], Fo[:, 0], Lo[:, 0] = u, ud, udd, w, -W + f, 0.0
        Wb[:, 0] = phi0 @ Y[0] if first_on == 0 else 0.0
        # the deck's displacement at its midspan and every span's middle at every sample, the
        # modal states only at the beam channel's samples (the bridge starts at rest: row 0 is 0)
        phi_out = beam.output_shapes
        beam_every = self._beam_every(problem)
        Mo = np.zeros((phi_out.shape[0], n_out))
        Qb = np.zeros(((n_out - 1) // beam_every + 1, nm))
        march(sub, h, first_on, last_on, G, Hq, Hv, R, vRp, beam.modes, grid["elem"],
              grid["shp"], row, conv_v, vs["SC"], vs["SK"], vs["internal"], Ac, vs["SAt"],
              vs["base_lhs"], kc, cc, W, vs["relax_a"], vs["relax_b"],
              phys.contact == "unilateral", bool(phys.interaction),
              u, ud, udd, w, Y, fprev, phi_out, beam_every, U, Ud, Udd, Wc, Fo, Lo, Mo, Qb, Wb)

        if not (np.all(np.isfinite(U)) and np.all(np.isfinite(Udd)) and np.all(np.isfinite(Y))):
            bad = int(np.argmax(~(np.all(np.isfinite(U), axis=0) & np.all(np.isfinite(Udd), axis=0))))
            raise EngineError(f"reference: non-finite state at t = {t_sensor[bad]:.4f} s")
        # (samples, channels) views, as the record takes them
        return {"u": U.T, "ud": Ud.T, "udd": Udd.T, "contact_disp": Wc.T, "contact_force": Fo.T,
                "bridge_disp": Wb.T, "deck_points": Mo, "modal": Qb, "lift_off": Lo.T,
                "contact_x": x[::sub].copy(), "h": h}

    def _vehicle_step(self, veh, h: float, g: float) -> dict:
        """The vehicle's side of the march at step ``h`` (cached per vehicle system and step:
        a run's fine and coarse marches and a sweep's runs share them).

        The vehicle's Newmark step (beta = 1/4, gamma = 1/2) is eliminated through its constant
        effective matrix: u'' = u0'' - S A^T f with S = (M + h/2 C + h^2/4 K)^-1."""
        key = (id(veh), h, g)
        hit = self._vehicle_steps.get(key)
        if hit is not None and hit[0] is veh:
            return hit[1]
        if len(self._vehicle_steps) >= 64:           # bound the cache over long sweeps
            self._vehicle_steps.clear()
        bh, gh = h * h / 4.0, h / 2.0
        Mv, Cv, Kv = veh.mass, veh.damping, veh.stiffness
        nc = len(veh.contacts)
        S = np.linalg.inv(Mv + gh * Cv + bh * Kv)
        Ac = np.ascontiguousarray(veh.coupling_matrix)             # (nc, n)
        SAt = S @ Ac.T                                             # (n, nc)
        P = Ac @ SAt                                               # (nc, nc)
        kc, cc = veh.contact_stiffness, veh.contact_damping
        W = veh.static_loads(g)
        # a flying wheel's massless contact point: k e + c de/dt = W, trapezoidal in time
        # (without a damper it sits at once where its spring carries W)
        with np.errstate(divide="ignore", invalid="ignore"):
            relax_a = np.where(cc > 0, (cc / h - kc / 2) / (cc / h + kc / 2), 0.0)
            relax_b = np.where(cc > 0, W / (cc / h + kc / 2), W / kc)
        out = {"A": Ac, "k": kc, "c": cc, "W": W, "SAt": SAt,
               "SC": S @ Cv, "SK": S @ Kv, "internal": bool(np.any(Cv) or np.any(Kv)),
               "base_lhs": np.eye(nc) + kc[:, None] * (bh * P) + cc[:, None] * (gh * P),
               "relax_a": relax_a, "relax_b": relax_b}
        self._vehicle_steps[key] = (veh, out)
        return out

    def _beam_every(self, problem) -> int:
        """Every how many samples the beam's nodal displacements are kept."""
        return max(1, int(round(problem.sampling_rate_hz / self.beam_rate_hz)))

    def _record(self, problem, states: dict, integrator: str) -> Record:
        """The record of one pass from the states at the samples (:meth:`_march`)."""
        beam = self.model(problem)
        phys = problem.physics
        t_sensor = problem.sample_times()
        deck = states["deck_points"]                  # the midspan, then each span's middle
        beam_every = self._beam_every(problem)
        meta = {"engine": self.name, "versions": self.versions(), "solver_step_s": states["h"],
                "integrator": integrator, "n_elements": beam.n_elements,
                "physics": {"convective_term": phys.convective_term,
                            "interaction": phys.interaction, "contact": phys.contact}}
        return Record.from_states(
            problem, t_sensor, u=states["u"], ud=states["ud"], udd=states["udd"],
            contact_x=states["contact_x"], contact_disp=states["contact_disp"],
            bridge_disp=states["bridge_disp"], contact_force=states["contact_force"],
            lift_off=states["lift_off"], midspan_disp=deck[0], span_mid_disp=deck[1:].T,
            beam_x=beam.node_x, beam_t=t_sensor[::beam_every],
            beam_disp=beam.nodal_displacements(states["modal"]), meta=meta)
