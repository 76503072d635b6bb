"""The Exudyn engine: an ANCF flexible-beam bridge with a sliding-joint sprung-mass vehicle.

Model (docs/design.md, "Physics conventions" and "Facts about the libraries")
-----------------------------------------------------------------------------
* Bridge: ``n_elements`` ``ObjectANCFCable2D`` elements on ``NodePoint2DSlope1`` nodes, bending
  stiffness EI, a realistic axial stiffness EA, mass per length m-bar, simply supported by
  ``CoordinateConstraint``s (x and y fixed at the left end, y at the right end), no dead load.
  Rayleigh damping C = alpha M + beta K fitted to ``damping_ratio`` in the first two bending modes
  *of this model* (measured with ``ComputeODE2Eigenvalues``): beta K as the cable's
  ``bendingDamping = beta EI`` and ``axialDamping = beta EA``, alpha M as an ``ObjectGenericODE2``
  whose damping matrix is alpha times the cable mass matrix that Exudyn itself assembles. The
  cables use Exudyn's reduced-order Gauss rules (``useReducedOrderIntegration``: order 3 for the
  bending work, still exact for the cubic elements' linear curvature, order 5 for the axial
  work), 5 % cheaper and the same frequencies.
* Road: the rigid approach and departure slabs are ANCF cables whose nodes are fixed, so the wheel
  slides from slab to deck to slab on one ``ObjectJointSliding2D``.
* Vehicle: a massless wheel (``NodePoint2D`` + ``MassPoint2D`` of zero mass) held on the road by the
  sliding joint (``useClassicalFormulation=False``; the classical one applies the load one step
  ahead) and driven at constant speed by a ``CoordinateConstraint`` whose offset is v t; the sprung
  mass (``Node1D`` + ``Mass1D``) sits on a ``CoordinateSpringDamperExt`` whose ``offset`` and
  ``velocityOffset`` carry the roughness, f_s = k (u_v - y_w - R(x)) + c (du_v/dt - dy_w/dt -
  v R'(x)). The spring's force and the drive's offset are Exudyn *symbolic* user functions
  (expression trees evaluated in C++: no Python runs during the solve) of the time t of each
  evaluation, the step's end t_(n+1) where generalized-alpha satisfies the equations of motion:
  R and v R' under the wheel are read from tables at step round(t / h) (balanced trees of
  ``IfThenElse``, since Exudyn's symbolic vectors take only integer indices), the drive is v t
  (constant speed) or a table. Measured on the paper's case (issue 18): the same record as the
  earlier Python ``PreStepUserFunction`` that set the offsets once per step (2e-8 relative RMS;
  it took 7 % of the solve), and about as fast: the solve itself (ANCF residuals about half,
  constraint reactions and sparse solves a seventh each) is Exudyn's C++. Because the wheel slides on the deformed deck, dy_w/dt
  contains the convective term v du_b/dx exactly (the default physics). The weight -m g acts on
  the wheel, so the body coordinate is u_v measured from static equilibrium and the force that
  the wheel passes to the road is the paper's F = -m g + f_s.
* Time integration: generalized-alpha (index 3, spectral radius 0.6) at a fixed step h (the
  sensor step unless the scenario sets ``solver_step_s``), sparse LU, Newton with modified
  Jacobians and an absolute residual tolerance a safe factor (``_FLOOR_SAFETY`` = 3) above the
  model's round-off floor: the cable's axial forces, EA / le times the rounding eps |X| of the
  nodal x coordinates, i.e. eps EA / le ||X||_2 over the deck's nodes (6e-4 N on the paper's
  bridge, where the residual measured in time stepping levels off at 5e-4 to 1e-3 N; Exudyn's
  frame is centred on midspan to halve |X|). A relative tolerance would not do: the residual's
  scale, the wheel load, changes from step to step on a rough road. The tolerance matters to the
  estimator: on class A, 1.2e-3 to 2.4e-3 N leave err2 where a fresh Jacobian in every step puts
  it (0.005 percentage points from the reference's), 3e-3 N moves it by 0.03 points. (Newton's
  increment as the criterion, Exudyn's ``residualMode = 1``, is no alternative: with modified
  Newton a stale Jacobian that misses the deck yields a tiny increment, and a wheel entering a
  bridge at rest was "converged" without ever loading it.)
* Richardson extrapolation: every pass is run at h and at 2 h and each continuous channel is
  combined as (4 y_h - y_2h) / 3, which removes generalized-alpha's O(h^2) error term (the rest
  is O(h^3)). On the steps that the 2 h run skips, its error estimate (y_2h - y_h) / 3 is
  interpolated by a cubic spline. Why it is needed: the double-pass estimator double-integrates
  u_v'' and takes a mass difference scaled by 1 / (lambda - 1) = 10, so it amplifies slow
  acceleration errors about a hundredfold. Measured on the paper's case (h = 1 ms): without
  extrapolation u_v'' is 2.1e-4 (relative RMS) off the reference engine, yet err2 comes out
  4.00 % instead of 0.93 % (classes A, C, E alike); the error is the scheme's O(h^2) global
  error (4.0, 1.35, 0.99 % at h = 1, 0.5, 0.25 ms; the reference engine's own Newmark, not
  extrapolated, gives 4.4 % at 1 ms), mostly below 5 Hz, and the error of the first 0.1 s alone
  (the start-up transient: the damper sees v R'(x0) from t = 0) moves err2 by 2.3 points.
  Extrapolated, u_v'' is 1.8e-5 off and err2 within 0.007 percentage points of the reference
  (A, C, E); running at h and 2 h costs 1.5 runs, where h and h / 2 would cost 3.
* Kinks: the wheel's massless vertical coordinate is algebraic; where its path has a kink
  (leaving the deck while the deck's end rotates, and in general entering it) its velocity
  jumps, which index-3 generalized-alpha answers with a ringing of the acceleration that decays
  only by the spectral radius per step (it alone would cost 1.6e-3 relative RMS of u_v'' on the
  smooth bridge). The engine therefore restarts the integrator at those instants with the wheel's
  right-hand velocity (an event restart, as event-driven ODE solvers do); the restart also starts
  the deck segment with a fresh Jacobian.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
import scipy.interpolate
import scipy.sparse

import exudyn as exu
from exudyn import itemInterface as ei

from .base import Engine, EngineError, Record, versions_of
from .problem import rayleigh_coefficients

__all__ = ["ExudynEngine"]

_OVT = exu.OutputVariableType
#: Newton's automatic residual tolerance, in units of the model's round-off floor.
_FLOOR_SAFETY = 3.0
#: Extra length [m] of the rigid slabs beyond the travelled path, so the wheel never leaves them.
_SLAB_MARGIN = 1.0


class _Model:
    """One assembled Exudyn system of a pass, with the item numbers the engine reads back."""


class ExudynEngine(Engine):
    """The Exudyn engine (see the module docstring).

    Parameters
    ----------
    substeps : int
        Solver steps per sensor sample when the scenario leaves ``solver_step_s`` unset.
    spectral_radius : float
        Generalized-alpha spectral radius at infinite frequency, in [0, 1).
    axial_stiffness_N : float
        EA [N] of the ANCF cable (axial modes stay far above the bending modes of interest).
    newton_tolerance_N : float, optional
        Absolute tolerance [N] of Newton's residual (the residual's scale is the wheel load m g).
        None: ``_FLOOR_SAFETY`` times the model's round-off floor (see the module docstring),
        about 1.7e-3 N on the paper's bridge; the value used is in the record's meta as
        ``newton_tolerance_N``.
    newton_max_iterations : int
        Newton iterations allowed per step before the step counts as not converged.
    restart_at_kinks : bool
        Restart the integrator where the wheel enters and leaves the deck (see the module
        docstring); False integrates the pass in one go.
    extrapolate : bool
        Run at h and 2 h and Richardson-extrapolate every continuous channel (see the module
        docstring); False returns the plain run at h (its O(h^2) error costs about 3 percentage
        points of err2 on the paper's case at h = 1 ms).
    beam_rate_hz : float
        Rate [Hz] of the nodal-displacement truth channel kept for visualization.
    """

    name = "exudyn"

    def __init__(self, substeps: int = 1, spectral_radius: float = 0.6,
                 axial_stiffness_N: float = 7.0e10, newton_tolerance_N: float | None = None,
                 newton_max_iterations: int = 25, restart_at_kinks: bool = True,
                 extrapolate: bool = True, beam_rate_hz: float = 100.0):
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1; got {substeps!r}")
        if not 0.0 <= spectral_radius < 1.0:
            raise ValueError(f"spectral_radius must be in [0, 1); got {spectral_radius!r}")
        if not axial_stiffness_N > 0:
            raise ValueError(f"axial_stiffness_N must be > 0; got {axial_stiffness_N!r}")
        if newton_tolerance_N is not None and not (
                isinstance(newton_tolerance_N, (int, float)) and math.isfinite(newton_tolerance_N)
                and newton_tolerance_N > 0):
            raise ValueError(f"newton_tolerance_N must be a finite number > 0 or None; "
                             f"got {newton_tolerance_N!r}")
        if not (isinstance(newton_max_iterations, int) and newton_max_iterations >= 1):
            raise ValueError(f"newton_max_iterations must be an integer >= 1; "
                             f"got {newton_max_iterations!r}")
        if not beam_rate_hz > 0:
            raise ValueError(f"beam_rate_hz must be > 0; got {beam_rate_hz!r}")
        self.substeps = substeps
        self.spectral_radius = float(spectral_radius)
        self.axial_stiffness_N = float(axial_stiffness_N)
        self.newton_tolerance_N = None if newton_tolerance_N is None else float(newton_tolerance_N)
        self.newton_max_iterations = newton_max_iterations
        self.restart_at_kinks = bool(restart_at_kinks)
        self.extrapolate = bool(extrapolate)
        self.beam_rate_hz = float(beam_rate_hz)
        self._modal: dict = {}

    def versions(self) -> dict:
        return versions_of("exudyn", "numpy")

    def settings(self) -> dict:
        """The engine's numerical settings (recorded in every record's meta)."""
        return {"substeps": self.substeps, "spectral_radius": self.spectral_radius,
                "axial_stiffness_N": self.axial_stiffness_N,
                "newton_tolerance_N": self.newton_tolerance_N,
                "newton_max_iterations": self.newton_max_iterations,
                "restart_at_kinks": self.restart_at_kinks, "extrapolate": self.extrapolate,
                "beam_rate_hz": self.beam_rate_hz}

    # ------------------------------------------------------------------ the bridge on its own
    def natural_frequencies_hz(self, scenario, count: int = 2) -> np.ndarray:
        """The first ``count`` bending frequencies [Hz] of this engine's ANCF bridge.

        Measured with ``ComputeODE2Eigenvalues`` on the assembled cable model, with the supports'
        vertical coordinates and the axial coordinates held fixed (so that no axial mode is
        counted as a bending mode).
        """
        from .problem import BridgeSystem
        omega = self._bridge_modal(BridgeSystem.from_bridge(scenario.bridge), (scenario.bridge, 1.0))["omega"]
        if not (isinstance(count, int) and 1 <= count <= omega.size):
            raise ValueError(f"count must be an integer in [1, {omega.size}]; got {count!r}")
        return omega[:count] / (2 * math.pi)

    def _bridge_modal(self, bridge, key) -> dict:
        """Bending circular frequencies, Rayleigh coefficients and mass matrix of the bridge (an
        ``engines.BridgeSystem``, cached by ``key``)."""
        key = (key, self.axial_stiffness_N)
        if key in self._modal:
            return self._modal[key]
        sc_ = exu.SystemContainer()
        mbs = sc_.AddSystem()
        nodes, _ = _add_bridge_cables(mbs, bridge, self.axial_stiffness_N, 0.0, -0.5 * bridge.span_m)
        held = _add_supports(mbs, bridge, nodes, 0.0, rigid=False)   # elastic ones as springs
        mbs.Assemble()
        # bending modes: hold the rigid supports' coordinates and every axial coordinate (x and
        # slope x; about the straight beam, bending and axial motion decouple)
        axial = [4 * i + j for i in range(len(nodes)) for j in (0, 2)]
        fixed = sorted(set(axial) | {4 * node + c for node, c in held})
        lam, _ = mbs.ComputeODE2Eigenvalues(constrainedCoordinates=fixed, useAbsoluteValues=True)
        omega = np.sqrt(np.asarray(lam))
        # the mass matrix Exudyn assembles for the cables (for the alpha M part of the damping)
        solver = exu.MainSolverStatic()
        settings = exu.SimulationSettings()
        settings.solution.file.write = False
        settings.solution.sensors.active = False
        with _quiet():
            solver.InitializeSolver(mbs, settings)
            solver.ComputeMassMatrix(mbs)
            mass = np.array(solver.GetSystemMassMatrix())
            solver.FinalizeSolver(mbs, settings)
        mass[np.abs(mass) < 1e-14 * np.abs(mass).max()] = 0.0
        alpha, beta = rayleigh_coefficients(omega[0], omega[1], bridge.damping_ratio)
        out = {"omega": omega, "mass": mass, "rayleigh_alpha": alpha, "rayleigh_beta": beta}
        self._modal[key] = out
        return out

    # ------------------------------------------------------------------ one pass
    def limitations(self, problem) -> list:
        out = []
        for c in problem.vehicle.contacts:
            if c.single_dof is None:
                out.append(f"contact {c.name!r} acts on a combination of DOFs: each tyre must act "
                           f"on one vehicle DOF here (use engine 'reference' or 'mujoco')")
        return out

    def _solve(self, problem) -> Record:
        t_sensor = problem.sample_times()
        sub = problem.substeps(self.substeps)
        h = 1.0 / problem.sampling_rate_hz / sub
        n_steps = (t_sensor.size - 1) * sub
        # the run at 2 h must reach the last sample: an odd step count gets one step more
        n_run = n_steps + (n_steps % 2 if self.extrapolate else 0)
        model = self._build(problem, h, n_run)
        rows = self._integrate(model, h, n_run)
        runs = [model]
        if self.extrapolate:
            coarse = self._build(problem, 2 * h, n_run // 2)
            # the error is smooth between the kinks of the wheels' paths (onto and off the
            # deck): label the rows by how many kinks they are past (a row at a kink: the side
            # the wheel came from, as in _integrate)
            x_run = problem.contact_x(np.arange(n_run + 1) * h)
            tol = 1e-9 * max(1.0, problem.bridge.span_m)
            segment = sum((x_run[:, k] > x_kink + tol).astype(int) for k in range(x_run.shape[1])
                          for x_kink in (0.0, problem.bridge.span_m))
            rows = _richardson(rows, self._integrate(coarse, 2 * h, n_run // 2), segment)
            runs.append(coarse)
        rows = {name: arr[:n_steps + 1] for name, arr in rows.items()}
        s = slice(0, None, sub)
        t = np.arange(n_steps + 1) * h
        x = problem.contact_x(t)
        R = model.R[:n_steps + 1]
        wy = rows["wheel_y"]
        on = problem.on_bridge(x)
        beam_every = max(1, int(round(1.0 / (self.beam_rate_hz * h))))
        integrator = f"generalized-alpha index 3, spectral radius {self.spectral_radius}"
        if self.extrapolate:
            integrator += (f", Richardson-extrapolated from steps h and 2h (h = {h:.3g} s; "
                           f"cubic-spline error estimate between the 2h steps)")
        physics = problem.physics
        meta = {"engine": self.name, "versions": self.versions(), "settings": self.settings(),
                "solver_step_s": h, "extrapolated": self.extrapolate,
                "integrator": integrator,
                "n_elements": problem.bridge.n_elements,
                "rayleigh_alpha": model.alpha, "rayleigh_beta": model.beta,
                "newton_tolerance_N": model.newton_tolerance,
                "restarts_at_s": [float(n * h) for n in model.restarts],
                "newton_iterations": sum(r.newton_iterations for r in runs),
                "jacobian_evaluations": sum(r.jacobians for r in runs),
                "physics": {"convective_term": physics.convective_term,
                            "interaction": physics.interaction, "contact": physics.contact}}
        return Record.from_states(
            problem, t_sensor, u=rows["u"][s], ud=rows["ud"][s], udd=rows["udd"][s],
            contact_x=x[s], contact_disp=(wy + R)[s], bridge_disp=np.where(on, wy, 0.0)[s],
            contact_force=(rows["fs"] - model.static_loads)[s], lift_off=np.zeros_like(wy[s]),
            midspan_disp=rows["mid"][s, 0], span_mid_disp=rows["mid"][s, 1:], beam_x=model.node_x,
            beam_t=t[::beam_every],
            beam_disp=rows["nodes"][::beam_every], meta=meta)

    def _build(self, problem, h: float, n_steps: int) -> _Model:
        """Assemble the Exudyn system of one pass."""
        bridge = problem.bridge
        modal = self._bridge_modal(problem.bridge, problem.bridge_key)
        alpha, beta = modal["rayleigh_alpha"], modal["rayleigh_beta"]
        veh = problem.vehicle
        span = bridge.span_m
        g = problem.gravity
        x0 = problem.contact_x(np.zeros(1))[0]              # every wheel's start [m]
        x_end = problem.end_m

        shift = -0.5 * span          # Exudyn's X = x - L/2 halves the round-off (see above)
        sc_ = exu.SystemContainer()
        mbs = sc_.AddSystem()
        ground = mbs.AddNode(ei.NodePointGround())
        m_ground = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))

        def fix(node, coordinate):
            mk = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=node, coordinate=coordinate))
            mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[m_ground, mk]))

        def slab(xa, xb):
            # a rigid road segment: a cable whose nodes are fixed (its own stiffness is irrelevant)
            na = [mbs.AddNode(ei.NodePoint2DSlope1(
                referenceCoordinates=[xx + shift, 0.0, 1.0, 0.0])) for xx in (xa, xb)]
            for nd in na:
                for cc in range(4):
                    fix(nd, cc)
            return mbs.AddObject(ei.ObjectANCFCable2D(
                nodeNumbers=na, length=xb - xa, massPerLength=1.0, bendingStiffness=1.0,
                axialStiffness=1.0))

        slab_start = min(float(x0.min()), 0.0) - _SLAB_MARGIN
        cables = [slab(slab_start, 0.0)]
        nodes, elements = _add_bridge_cables(mbs, bridge, self.axial_stiffness_N, beta, shift)
        cables += elements
        fix(nodes[0], 0)                                   # the deck's axial position
        _add_supports(mbs, bridge, nodes, beta, rigid=True)
        cables.append(slab(span, max(x_end, span) + _SLAB_MARGIN))
        if alpha > 0:
            n = modal["mass"].shape[0]
            damping = exu.MatrixContainer()
            damping.SetWithSparseMatrix(scipy.sparse.csr_matrix(alpha * modal["mass"]),
                                        numberOfRows=n, numberOfColumns=n, useDenseMatrix=False)
            zero = exu.MatrixContainer()
            zero.SetWithSparseMatrix(scipy.sparse.csr_matrix((n, n)), numberOfRows=n,
                                     numberOfColumns=n, useDenseMatrix=False)
            mbs.AddObject(ei.ObjectGenericODE2(nodeNumbers=nodes, massMatrix=zero,
                                               dampingMatrix=damping))
        cable_markers = [mbs.AddMarker(ei.MarkerBodyCable2DCoordinates(bodyNumber=e))
                         for e in cables]
        lengths = [mbs.GetObjectParameter(e, "length") for e in cables]
        offsets = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])

        # the vehicle: one Node1D per DOF (a mass point, or a pitch coordinate carrying its
        # inertia), its own springs and dampers as one linear element, u from static equilibrium
        u0 = problem.static_state()
        dof_nodes = [mbs.AddNode(ei.Node1D(referenceCoordinates=[0.0], initialCoordinates=[float(u0[i])],
                                           initialVelocities=[0.0])) for i in range(veh.n_dof)]
        M = np.asarray(veh.mass)
        diagonal = np.count_nonzero(M - np.diag(np.diag(M))) == 0
        if diagonal:
            for i, nd in enumerate(dof_nodes):
                mbs.AddObject(ei.ObjectMass1D(nodeNumber=nd, mass=float(M[i, i])))
        if not diagonal or np.any(veh.stiffness) or np.any(veh.damping):
            mbs.AddObject(ei.ObjectGenericODE2(
                nodeNumbers=dof_nodes, massMatrix=_matrix_container(np.zeros_like(M) if diagonal else M),
                stiffnessMatrix=_matrix_container(veh.stiffness),
                dampingMatrix=_matrix_container(veh.damping)))
        dof_markers = [mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=nd, coordinate=0))
                       for nd in dof_nodes]

        # one massless wheel per contact: driven along x, held on the road by its own sliding
        # joint, loaded with its static load -W_k; its tyre (or, for the paper's sprung mass,
        # suspension) spring-damper carries R(x_k) and v R'(x_k)
        t_grid = np.arange(n_steps + 1) * h
        xk = problem.contact_x(t_grid)
        vk = problem.contact_speed(t_grid)
        R, Rp = problem.road_at_contacts(t_grid)
        vRp = vk * Rp
        travel = xk - xk[0]                                   # each wheel's drive offset
        W = veh.static_loads(g)
        wheels, drives, springs = [], [], []
        for k, contact in enumerate(veh.contacts):
            wheel = mbs.AddNode(ei.NodePoint2D(referenceCoordinates=[float(x0[k]) + shift, 0.0],
                                               initialCoordinates=[0.0, 0.0],
                                               initialVelocities=[float(vk[0, k]), 0.0]))
            mbs.AddObject(ei.ObjectMassPoint2D(nodeNumber=wheel, mass=0.0))
            m_wheel = mbs.AddMarker(ei.MarkerNodePosition(nodeNumber=wheel))
            m_wheel_x = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=wheel, coordinate=0))
            m_wheel_y = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=wheel, coordinate=1))
            drives.append(mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[m_ground, m_wheel_x],
                                                                offset=0.0)))    # v t, every step
            data = mbs.AddNode(ei.NodeGenericData(numberOfDataCoordinates=2,
                                                  initialCoordinates=[0, float(x0[k]) - slab_start]))
            mbs.AddObject(ei.ObjectJointSliding2D(
                markerNumbers=[m_wheel, cable_markers[0]], slidingMarkerNumbers=cable_markers,
                slidingMarkerOffsets=offsets, nodeNumber=data, useClassicalFormulation=False))
            mbs.AddLoad(ei.LoadCoordinate(markerNumber=m_wheel_y, load=-float(W[k])))
            # f_k = k (u_dof - y_w - offset) + c (du_dof/dt - dy_w/dt - velocityOffset)
            springs.append(mbs.AddObject(ei.CoordinateSpringDamperExt(
                markerNumbers=[m_wheel_y, dof_markers[contact.single_dof]],
                stiffness=contact.stiffness_N_m, damping=contact.damping_N_s_m,
                offset=float(R[0, k]), velocityOffset=float(vRp[0, k]))))
            wheels.append(wheel)
        # the road under each wheel and its drive, as symbolic user functions (Exudyn evaluates
        # their expression trees in C++, no Python call per step or Newton iteration): at the
        # time t of an evaluation, the step end t_(n+1) where generalized-alpha satisfies the
        # equations of motion, the tables' entry n + 1 = round(t / h)
        model_functions = _symbolic_road(mbs, h, n_steps, springs, drives, R, vRp,
                                         None if problem.uniform_motion else travel, vk[0])

        # sensors, stored in memory at every step
        def sensor(item, **kw):
            return mbs.AddSensor(item(storeInternal=True, writeToFile=False, **kw))

        node_x = bridge.node_x
        sensors = {
            "u": [sensor(ei.SensorNode, nodeNumber=nd, outputVariableType=_OVT.Coordinates)
                  for nd in dof_nodes],
            "ud": [sensor(ei.SensorNode, nodeNumber=nd, outputVariableType=_OVT.Coordinates_t)
                   for nd in dof_nodes],
            "udd": [sensor(ei.SensorNode, nodeNumber=nd, outputVariableType=_OVT.Coordinates_tt)
                    for nd in dof_nodes],
            "wheel_y": [sensor(ei.SensorNode, nodeNumber=wh, outputVariableType=_OVT.Displacement)
                        for wh in wheels],
            "fs": [sensor(ei.SensorObject, objectNumber=sp, outputVariableType=_OVT.Force)
                   for sp in springs],
            "mid": [sensor(ei.SensorBody, bodyNumber=elements[e], localPosition=[xm - node_x[e], 0.0, 0.0],
                           outputVariableType=_OVT.Displacement)
                    for xm in (0.5 * span, *bridge.span_midpoints_m)
                    for e in [min(int(np.searchsorted(node_x, xm, side="right")) - 1, bridge.n_elements - 1)]],
            "nodes": [sensor(ei.SensorNode, nodeNumber=nd, outputVariableType=_OVT.Displacement)
                      for nd in nodes],
        }
        mbs.Assemble()

        model = _Model()
        model.symbolic = model_functions      # the expression trees live as long as the model
        model.system_container = sc_
        model.mbs = mbs
        model.sensors = sensors
        model.node_x = node_x
        model.R = R
        model.static_loads = W
        model.h = h
        model.alpha, model.beta = alpha, beta
        # round-off floor of the residual: the cable's axial forces EA/le times the rounding
        # eps |X| of the nodal x coordinates, summed over the nodes (the module docstring)
        floor = np.finfo(float).eps * self.axial_stiffness_N / float(np.min(bridge.element_length_m)) \
            * float(np.linalg.norm(node_x + shift))
        model.newton_tolerance = (self.newton_tolerance_N if self.newton_tolerance_N is not None
                                  else _FLOOR_SAFETY * floor)
        model.wheel_y_indices = [mbs.GetNodeODE2Index(wh) + 1 for wh in wheels]
        model.first_bridge_node_index = mbs.GetNodeODE2Index(nodes[0])
        model.speeds = vk
        # restarts where a wheel's path has a kink: onto the deck and off it
        kinks = {}          # step -> [(wheel, onto the deck?)], and whether the kink is on the step
        on_step = {}
        tol = 1e-9 * max(1.0, span)
        for k in range(len(wheels)):
            for onto_deck, x_kink in ((True, 0.0), (False, span)):
                past = np.flatnonzero(xk[:, k] >= x_kink - tol)
                n_k = int(past[0]) if past.size else -1
                if 0 < n_k < n_steps:
                    kinks.setdefault(n_k, []).append((k, onto_deck))
                    exact = abs(xk[n_k, k] - x_kink) <= tol
                    on_step[n_k] = on_step.get(n_k, True) and exact
        model.restarts = sorted(kinks) if self.restart_at_kinks else []
        model.kinks = {n_k: (events, on_step[n_k]) for n_k, events in kinks.items()}
        return model

    def _settings(self, h: float, tolerance: float) -> "exu.SimulationSettings":
        s = exu.SimulationSettings()
        ti = s.timeIntegration
        ti.generalizedAlpha.spectralRadius = self.spectral_radius
        ti.generalizedAlpha.computeInitialAccelerations = True
        ti.newton.relativeTolerance = 1e-12         # the absolute tolerance decides
        ti.newton.absoluteTolerance = tolerance
        ti.newton.maxIterations = self.newton_max_iterations
        ti.newton.useModifiedNewton = True
        ti.adaptiveStep = False                     # a failed step is an error, not a smaller one
        ti.discontinuous.iterationTolerance = 1e-9  # redo a step whose wheel crossed an element end
        ti.verboseMode = 0
        s.solution.file.write = False
        s.solution.sensors.writePeriod = h
        s.linearSolver.solverType = exu.LinearSolverType.EigenSparse
        s.show.statistics = False
        return s

    def _integrate(self, model: _Model, h: float, n_steps: int) -> dict:
        """Run the pass segment by segment; return every channel at every step."""
        mbs = model.mbs
        bounds = [0] + model.restarts + [n_steps]
        parts: dict = {}
        model.newton_iterations = 0
        model.jacobians = 0
        for seg, (n_a, n_b) in enumerate(zip(bounds[:-1], bounds[1:])):
            if seg > 0:
                self._restart_state(model, events=model.kinks[n_a][0])
            settings = self._settings(h, model.newton_tolerance)
            ti = settings.timeIntegration
            ti.startTime = n_a * h
            ti.endTime = n_b * h
            ti.numberOfSteps = n_b - n_a
            self._run_solver(mbs, settings)
            solver = mbs.sys["dynamicSolver"]
            model.newton_iterations += int(solver.it.newtonStepsCount)
            model.jacobians += int(solver.it.newtonJacobiCount)
            column = {"u": 1, "ud": 1, "udd": 1, "wheel_y": 2, "fs": 1, "mid": 2, "nodes": 2}
            seg_rows = {name: np.column_stack([mbs.GetSensorStoredData(sn)[:, column[name]]
                                               for sn in sns])
                        for name, sns in model.sensors.items()}

            n_rows = n_b - n_a + 1
            for name, arr in seg_rows.items():
                if arr.shape[0] != n_rows:
                    raise EngineError(f"exudyn: segment {seg} stored {arr.shape[0]} samples of "
                                      f"{name}, expected {n_rows}")
                if seg == 0:
                    parts[name] = [arr]
                elif model.kinks[n_a][1]:
                    # the kink is on this sample: keep the previous segment's value there (the
                    # wheel still counts as on the side it came from, as in the reference engine)
                    parts[name].append(arr[1:])
                else:                             # the kink was inside the last step: restart's
                    parts[name][-1] = parts[name][-1][:-1]
                    parts[name].append(arr)
        return {name: np.concatenate(p) for name, p in parts.items()}

    def _restart_state(self, model: _Model, events) -> None:
        """Make the current state the initial state, with the right-hand velocity of each wheel
        in ``events`` ((wheel index, onto the deck?) pairs)."""
        sd = model.mbs.systemData
        current = exu.ConfigurationType.Current
        sd.SetSystemState(systemStateList=sd.GetSystemState(configuration=current),
                          configuration=exu.ConfigurationType.Initial)
        vel = np.array(sd.GetODE2Coordinates_t(configuration=current))
        q = np.array(sd.GetODE2Coordinates(configuration=current))
        i = model.first_bridge_node_index
        step = int(round(sd.GetTime() / model.h)) if model.h else 0
        for k, onto_deck in events:
            # onto the deck at its first support: y = the deck's there (an elastic bearing has
            # sagged) and dy/dt = du_b/dt + v du_b/dx; onto the rigid slab: y = 0, dy/dt = 0
            v = float(model.speeds[min(step, model.speeds.shape[0] - 1), k])
            j = model.wheel_y_indices[k]
            q[j] = q[i + 1] if onto_deck else 0.0
            vel[j] = vel[i + 1] + v * q[i + 3] / (1.0 + q[i + 2]) if onto_deck else 0.0
        sd.SetODE2Coordinates(coordinates=list(q), configuration=exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_t(coordinates=list(vel), configuration=exu.ConfigurationType.Initial)

    @staticmethod
    def _run_solver(mbs, settings) -> None:
        """Run ``SolveDynamic``; raise EngineError with the time and the reason if it fails."""
        try:
            with _quiet():
                ok = mbs.SolveDynamic(settings, showCausingItems=False)
        except Exception as exc:                  # exudyn raises SolverError (or another error)
            ok = False
            raised = f"{type(exc).__name__}: {exc}"
        else:
            raised = ""
        if ok:
            return
        solver = mbs.sys.get("dynamicSolver") if hasattr(mbs.sys, "get") else None
        t = mbs.systemData.GetTime()
        reasons = []
        if solver is not None:
            conv = solver.conv
            newton = settings.timeIntegration.newton
            if conv.linearSolverFailed:
                reasons.append("the linear solver failed (singular system matrix)")
            elif conv.newtonSolutionDiverged:
                reasons.append("Newton's iteration diverged")
            elif not conv.newtonConverged:
                reasons.append(f"Newton's residual stayed at {conv.residual:.3g} N, above the "
                               f"tolerance {newton.absoluteTolerance:.3g} N, after "
                               f"{newton.maxIterations} iterations")
            detail = solver.GetErrorString()
            if detail:
                reasons.append(f"exudyn: {detail}")
        if raised:
            reasons.append(raised)
        raise EngineError(f"exudyn: the solver did not converge at t = {t:.4f} s ("
                          f"{'; '.join(reasons) or 'no reason given'}); no record is returned")


def _richardson(fine: dict, coarse: dict, segment=None) -> dict:
    """Richardson-extrapolate the channels of a run at step h with those of a run at 2 h.

    ``fine`` has n + 1 rows per channel (n even), ``coarse`` n / 2 + 1 at the even rows. Each
    channel becomes (4 y_h - y_2h) / 3 = y_h - e with e = (y_2h - y_h) / 3, the estimated O(h^2)
    error of the run at h. On the odd rows e is a cubic spline through its values at the even
    rows of the same ``segment`` (an integer label per fine row: the error is smooth between the
    kinks of the wheel's path, not across them; None: one segment).
    """
    out = {}
    for name, y in fine.items():
        y2 = coarse[name]
        if y.shape[0] != 2 * y2.shape[0] - 1:
            raise EngineError(f"exudyn: Richardson extrapolation needs 2 n + 1 fine and n + 1 "
                              f"coarse rows; got {y.shape[0]} and {y2.shape[0]} of {name}")
        rows = np.arange(y.shape[0])
        seg = np.zeros(rows.size, dtype=int) if segment is None else np.asarray(segment)
        err = np.empty_like(y)
        err[::2] = (y2 - y[::2]) / 3.0
        for label in np.unique(seg):
            mine = seg == label
            even = rows[mine & (rows % 2 == 0)]
            odd = rows[mine & (rows % 2 == 1)]
            if odd.size == 0:
                continue
            if even.size == 0:                    # a lone odd row between two close kinks
                even = rows[::2][np.abs(rows[::2] - odd[0]).argmin()][None]
            if even.size == 1:
                err[odd] = err[even[0]]
            else:
                kind = "not-a-knot" if even.size >= 4 else "natural"
                spline = scipy.interpolate.CubicSpline(even, err[even], axis=0, bc_type=kind)
                err[odd] = spline(odd)
        out[name] = y - err
    return out


@contextlib.contextmanager
def _quiet():
    """Keep Exudyn's console messages (its solver-failure banner) out of the caller's output."""
    before = exu.config.printToConsole
    exu.config.printToConsole = False
    try:
        yield
    finally:
        exu.config.printToConsole = before


def _add_bridge_cables(mbs, bridge, axial_stiffness: float, beta: float, x_shift: float = 0.0):
    """Nodes and ANCF cable elements of the bridge deck (an ``engines.BridgeSystem``: its nodes,
    per-element EI and mass per length; no supports, no alpha M damping)."""
    x = bridge.node_x
    nodes = [mbs.AddNode(ei.NodePoint2DSlope1(referenceCoordinates=[float(xi) + x_shift, 0.0, 1.0, 0.0]))
             for xi in x]
    elements = [mbs.AddObject(ei.ObjectANCFCable2D(
        nodeNumbers=[nodes[i], nodes[i + 1]], length=float(bridge.element_length_m[i]),
        massPerLength=float(bridge.element_mass_kg_m[i]),
        bendingStiffness=float(bridge.element_EI_N_m2[i]), axialStiffness=axial_stiffness,
        bendingDamping=beta * float(bridge.element_EI_N_m2[i]), axialDamping=beta * axial_stiffness,
        useReducedOrderIntegration=1)) for i in range(len(nodes) - 1)]
    return nodes, elements


def _add_supports(mbs, bridge, nodes, beta: float, rigid: bool) -> list:
    """The bridge's supports on the cable nodes: a rigid vertical support (or clamp) as a
    coordinate constraint (only with ``rigid``; the eigen-analysis holds those coordinates
    instead), an elastic one as a spring-damper to the ground on the node's y (vertical) or y
    slope (rotational) coordinate, its damper beta k (the Rayleigh beta K of its stiffness).
    Returns the held (node index, coordinate) pairs."""
    ground = mbs.AddNode(ei.NodePointGround())
    m_ground = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
    held = []
    x = bridge.node_x
    for xs, kv, kr in zip(bridge.support_x_m, bridge.support_vertical_N_m,
                          bridge.support_rotational_N_m_rad):
        i = int(np.argmin(np.abs(x - xs)))
        for coordinate, stiffness in ((1, kv), (3, kr)):
            if stiffness == 0:
                continue
            marker = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=nodes[i], coordinate=coordinate))
            if np.isinf(stiffness):
                held.append((i, coordinate))
                if rigid:
                    mbs.AddObject(ei.CoordinateConstraint(markerNumbers=[m_ground, marker]))
            else:
                mbs.AddObject(ei.CoordinateSpringDamper(markerNumbers=[m_ground, marker],
                                                        stiffness=float(stiffness),
                                                        damping=beta * float(stiffness)))
    return held


def _symbolic_road(mbs, h: float, n_steps: int, springs, drives, R, vRp, travel, speeds) -> list:
    """Give each wheel's spring-damper its road and each drive its travel as Exudyn symbolic user
    functions of time (expression trees evaluated in C++, so no Python runs per step or Newton
    iteration): f_k = k (u - y_w - R_k) + c (u' - y_w' - v R'_k) and x_k - x_k(0) = travel_k,
    each read from its table at step n = round(t / h), clipped to the pass (``travel`` None: the
    constant speeds ``speeds``, x_k - x_k(0) = v_k t).

    Exudyn's symbolic vectors take only integer indices, so a table is a balanced tree of
    ``IfThenElse`` nodes on n, which Exudyn evaluates along one path (log2 of the steps
    comparisons, 0.5 us a lookup). The symbolic recording is switched on while the trees are
    built. Returns the functions, which must stay alive as long as the system."""
    from exudyn.advancedUtilities import CreateSymbolicUserFunction
    esym = exu.symbolic
    inv_h = 1.0 / h

    def spring_force(tables):               # (Exudyn checks the signature argument by argument)
        def force(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset,
                  velocityOffset, dynamicFrictionForce, staticFrictionOffsetForce,
                  exponentialDecayStatic, viscousFrictionFactor, frictionProportionalZone):
            n = _step_index(esym, t, inv_h, n_steps)
            road, rate = (_lookup(esym, table, n) for table in tables)
            return stiffness * (displacement - road) + damping * (velocity - rate)
        return force

    def drive_offset(table, speed):
        def offset(mbs, t, itemNumber, lOffset):
            if table is None:
                return speed * t
            return _lookup(esym, table, _step_index(esym, t, inv_h, n_steps))
        return offset

    out = []
    for k, spring in enumerate(springs):
        fn = CreateSymbolicUserFunction(mbs, spring_force((R[:, k], vRp[:, k])),
                                        "springForceUserFunction", spring)
        mbs.SetObjectParameter(spring, "springForceUserFunction", fn)
        out.append(fn)
    for k, drive in enumerate(drives):
        fn = CreateSymbolicUserFunction(mbs, drive_offset(None if travel is None else travel[:, k],
                                                          float(speeds[k])),
                                        "offsetUserFunction", drive)
        mbs.SetObjectParameter(drive, "offsetUserFunction", fn)
        out.append(fn)
    return out


def _step_index(esym, t, inv_h: float, n_steps: int):
    """The symbolic step number round(t / h), clipped to [0, n_steps]."""
    return esym.min(esym.max(esym.round(t * inv_h), 0.0), float(n_steps))


def _lookup(esym, values, n):
    """values[n] for a symbolic integer n: a balanced tree of IfThenElse nodes."""
    values = [float(v) for v in values]

    def tree(lo, hi):
        if hi - lo == 1:
            return esym.Real(values[lo])
        mid = (lo + hi) // 2
        return esym.IfThenElse(n < mid, tree(lo, mid), tree(mid, hi))
    return tree(0, len(values))


def _matrix_container(matrix) -> "exu.MatrixContainer":
    """An Exudyn dense matrix container of ``matrix``."""
    out = exu.MatrixContainer()
    out.SetWithDenseMatrix(np.asarray(matrix, dtype=float), useDenseMatrix=True)
    return out
