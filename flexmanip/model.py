"""The flexible manipulator as a CasADi Lagrangian.

:class:`FlexibleManipulator` writes the kinetic energy ``T(q, qdot)`` and the
potential energy ``V(q)`` as CasADi SX expressions and lets CasADi's
algorithmic differentiation form Lagrange's equations (paper eq. 17)::

    M(q) qddot = f(q, qdot, u),   M = d2T/dqdot2,
    f = Q(u) + dL/dq - (d2L/dqdot dq) qdot + Q_damping,   L = T - V.

A point of link ``i`` at distance ``x`` from the hub rim is at
``O_i + (r_h + x - delta(x)) e_x(beta_i) + w(x) e_y(beta_i)`` with the hub angle
``beta_i``, the Hermite-cubic deflection ``w`` and the axial shortening
``delta(x) = 1/2 int_0^x w'^2`` (paper eq. 13).  Putting ``delta`` in the
kinematics, instead of the paper's velocity-dependent axial-force potential
(eqs. 11-12, 22), makes T and V produce the geometric stiffening by
themselves, with the centrifugal and gravitational axial loads of everything
distal to each link, and keeps ``T + V`` conserved.  The next joint sits at
the tip and turns with its slope when ``tip_slope_coupling`` is on.  The docs'
conventions page gives the coordinates and where the code departs from the
paper's printed equations.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import codegen, fem
from ._symbolic import spd_solve
from .interface import DerivedCache
from .params import ManipulatorParams

__all__ = ["FlexibleManipulator"]

# Gauss points per element: exact for |dP/dt|^2, a polynomial in x of degree 10
# with foreshortening (delta is quintic) and 6 without it.
_GAUSS_STIFFENING = 6
_GAUSS_LINEAR = 4


@dataclass(frozen=True)
class _LinkLayout:
    theta: int                  # index of theta_i in q
    psi: int | None             # index of psi_i, None for a rigid joint
    elastic: tuple[int, ...]    # indices of w_i_1, s_i_1, ..., w_i_n, s_i_n


class FlexibleManipulator:
    """Planar N-link arm with flexible links and joints.

    Parameters
    ----------
    params : ManipulatorParams
        The arm. See :class:`flexmanip.ManipulatorParams`.
    compile : {"auto", True, False}
        Compiled C versions of the simulation right-hand side
        (:mod:`flexmanip.codegen`), cached on disk.  ``"auto"`` (default):
        on first use by the simulator, loaded from the cache, or compiled if
        a C compiler is found and the model is small enough to compile in a
        few seconds (``codegen.AUTO_MAX_INSTRUCTIONS``) or the simulation is
        long enough that compiling pays (``codegen.compile_pays``);
        ``True``: compiled now; ``False``: CasADi's virtual machine only.
        Without a compiler a :class:`~flexmanip.codegen.CompilationWarning`
        is issued and the VM is used.  ``FLEXMANIP_NO_COMPILE=1`` in the
        environment turns it off everywhere.

    Attributes
    ----------
    params : ManipulatorParams
        The parameters the model was built from.
    nq, nx, nu : int
        Number of generalised coordinates, states ``x = [q, qdot]`` and inputs
        (one torque per joint).
    coordinate_names : list of str
        ``theta1, psi1, theta2, psi2, ...`` (``psi`` only for flexible joints),
        then for each link ``i`` and node ``k = 1..n_i``: ``w{i}_{k}`` (nodal
        deflection, m) and ``s{i}_{k}`` (nodal slope, rad).
    state_names : list of str
        ``coordinate_names`` followed by the same names with ``_dot``.
    ode : casadi.Function
        ``(x, u) -> xdot``.
    mass_matrix : casadi.Function
        ``(q) -> M`` (nq x nq), symmetric positive definite.
    force : casadi.Function
        ``(x, u) -> f`` with ``M(q) qddot = f``: torques, gravity, elastic,
        centrifugal/Coriolis and damping forces.
    energy : casadi.Function
        ``(x) -> T + V``; constant when ``u = 0`` and there is no damping.
    kinetic_energy, potential_energy : casadi.Function
        ``(x) -> T`` and ``(x) -> V``.
    tip_deflection : casadi.Function
        ``(x) -> (N,)`` transverse deflection of each link's tip in its hub
        frame (0 for a rigid link).
    end_effector : casadi.Function
        ``(x) -> (2,)`` XY position of the last tip (the payload point).
    joint_positions : casadi.Function
        ``(x) -> (2, N)`` XY position of every joint axis.
    hub_angles : casadi.Function
        ``(x) -> (N,)`` absolute hub angles ``beta_i``.
    centerline : casadi.Function
        ``(x) -> (2, K)`` points along the deformed arm, for drawing; the
        link of each column is in ``centerline_link``.
    input_matrix : numpy.ndarray
        ``B`` (nq x nu) with generalised force ``Q = B u`` (torque ``tau_i``
        acts on ``theta_i``).
    build_time : float
        Seconds spent forming the expressions and functions.
    cache : DerivedCache
        Functions derived from the model on demand (Jacobians, integrators,
        the compiled right-hand side), each built once
        (:class:`flexmanip.DerivedCache`).
    is_reduced : bool
        False (True on a :class:`~flexmanip.ReducedManipulator`).
    full_model : FlexibleManipulator
        The model itself (a reduction's full model on a reduction).
    reduction : None
        (The :class:`~flexmanip.ReductionRecipe` on a reduction.)

    Notes
    -----
    Satisfies :class:`flexmanip.ManipulatorModel`, the interface every model
    offers; so do its reductions.
    """

    def __init__(self, params: ManipulatorParams, compile: "bool | str" = "auto") -> None:
        if not isinstance(params, ManipulatorParams):
            raise TypeError(f"params must be a ManipulatorParams, got {type(params).__name__}")
        compile_enabled = codegen.compile_enabled(compile)   # validates the switch before the build
        start = time.perf_counter()
        self.params = params
        self._compile_enabled = compile_enabled
        self._compile_auto = compile is not True
        self.cache = DerivedCache()
        self._define_coordinates()
        self.nq = len(self.coordinate_names)
        self.nx = 2 * self.nq
        self.nu = params.n_links
        self.state_names = self.coordinate_names + [n + "_dot" for n in self.coordinate_names]
        self._build()
        self.build_time = time.perf_counter() - start
        if compile is True and self._compile_enabled:
            self.compiled  # noqa: B018 - compile (or load from the cache) now

    @property
    def compiled(self) -> "object | None":
        """Compiled simulation functions (:class:`flexmanip.codegen.CompiledModel`), or None.

        Compiled (or loaded from the on-disk cache) on first access; None when
        compilation is switched off or impossible (then with a warning).
        Kept in :attr:`cache` (entry ``"codegen.compiled"``).
        """
        return self.cache.get("codegen.compiled", self._compile_on_first_use)

    def _compile_on_first_use(self) -> "object | None":
        if not self._compile_enabled:
            return None
        return codegen.try_compile(self, auto=self._compile_auto)

    # ------------------------------------------------------------------
    # what kind of model (flexmanip.ManipulatorModel)
    # ------------------------------------------------------------------
    @property
    def is_reduced(self) -> bool:
        """False: this is the finite-element arm itself (True on its reductions)."""
        return self.full_model is not self

    @property
    def full_model(self) -> "FlexibleManipulator":
        """The full arm this model stands for: the model itself (a reduction's full model on a reduction)."""
        return self

    @property
    def reduction(self) -> "object | None":
        """None: a full model is not a reduction (a :class:`~flexmanip.ReductionRecipe` on reductions)."""
        return None

    # ------------------------------------------------------------------
    # coordinates
    # ------------------------------------------------------------------
    def _define_coordinates(self) -> None:
        """Set :attr:`coordinate_names` (and the per-link index layout) from :attr:`params`.

        Called by the constructor before :meth:`_build`; a subclass with other
        coordinates overrides both.
        """
        self.coordinate_names, self._layout = _coordinate_layout(self.params)

    @property
    def theta_indices(self) -> list[int]:
        """Indices of the shaft angles ``theta_i`` in ``q``."""
        return [l.theta for l in self._layout]

    @property
    def psi_indices(self) -> list[int]:
        """Indices of the torsional deflections ``psi_i`` in ``q`` (flexible joints only)."""
        return [l.psi for l in self._layout if l.psi is not None]

    @property
    def elastic_indices(self) -> list[list[int]]:
        """Per link, the indices of its nodal coordinates ``w, s`` in ``q``."""
        return [list(l.elastic) for l in self._layout]

    def index(self, name: str) -> int:
        """Position of a coordinate or state name in ``q`` or ``x``.

        Parameters
        ----------
        name : str
            A coordinate name (its position in ``q``, which is also its
            position in ``x``) or a state name, one of :attr:`state_names`
            (e.g. ``"theta1"``, ``"w1_2_dot"``).

        Returns
        -------
        int
            Position of ``name`` in :attr:`state_names`.

        Raises
        ------
        TypeError
            If ``name`` is not a string.
        KeyError
            If ``name`` is not in :attr:`state_names`.
        """
        from ._validate import instance

        instance("name", name, str, what=f"a state name (str, one of {self.state_names})")
        try:
            return self.state_names.index(name)
        except ValueError:
            raise KeyError(f"unknown state name {name!r}; known: {self.state_names}") from None

    # ------------------------------------------------------------------
    # energies and equations of motion
    # ------------------------------------------------------------------
    def _build(self) -> None:
        q = ca.SX.sym("q", self.nq)
        qd = ca.SX.sym("qd", self.nq)
        u = ca.SX.sym("u", self.nu)
        T, V, Q_damp, outputs = self.energies(q, qd)
        self._make_functions(q, qd, u, T, V, Q_damp, outputs)

    def energies(self, q: ca.SX, qd: ca.SX, params: "object | None" = None
                 ) -> tuple[ca.SX, ca.SX, ca.SX, dict]:
        """The energies, damping forces and outputs of the arm as SX expressions in ``q, qd``.

        Parameters
        ----------
        q, qd : casadi.SX
            Coordinate and velocity symbols (``nq`` each).
        params : object, optional
            The parameters to build from (default :attr:`params`): anything
            with the fields of :class:`ManipulatorParams` (and of its links,
            joints, payload) and this model's coordinate layout, whose
            ``EI``, ``mass_per_length``, hub and shaft inertias, stiffness,
            damping, Rayleigh coefficients, payload and gravity may be
            ``casadi.SX`` symbols: derivatives with respect to the arm's
            parameters (identification).

        Returns
        -------
        (T, V, Q_damp, outputs)
            Kinetic and potential energy, damping forces (``nq``) and a dict of
            output expressions (``tip_deflection``, ``end_effector``,
            ``joint_positions``, ``hub_angles``, ``centerline``).
        """
        if self.is_reduced:
            raise TypeError("energies() builds the finite-element arm; call it on the full model (model.full_model)")
        p = self.params if params is None else params
        n_gauss = _GAUSS_STIFFENING if p.stiffening else _GAUSS_LINEAR

        T = 0.0
        V = 0.0
        Q_damp = ca.SX.zeros(self.nq)
        draw: list[ca.SX] = []
        draw_link: list[int] = []
        tips, hub_angles, joints_xy = [], [], []

        origin = ca.SX.zeros(2)       # joint axis, world frame
        v_origin = ca.SX.zeros(2)     # its velocity, in the frame of the previous hub
        phi, phi_dot = ca.SX(0.0), ca.SX(0.0)   # absolute angle (and rate) of the joint frame
        beta_prev = ca.SX(0.0)
        for i, (link, joint, lay) in enumerate(zip(p.links, p.joints, self._layout)):
            psi = q[lay.psi] if lay.psi is not None else 0.0
            psi_dot = qd[lay.psi] if lay.psi is not None else 0.0
            alpha, alpha_dot = phi + q[lay.theta], phi_dot + qd[lay.theta]   # motor shaft
            beta, beta_dot = alpha + psi, alpha_dot + psi_dot                # hub
            # velocity of the joint axis, expressed in this hub's frame
            v_origin = _rotate(v_origin, -(beta - beta_prev))
            ex = ca.vertcat(ca.cos(beta), ca.sin(beta))
            ey = ca.vertcat(-ca.sin(beta), ca.cos(beta))
            joints_xy.append(origin)
            hub_angles.append(beta)

            # shaft and hub (paper eq. 7), translating masses at the joint, joint spring
            T += 0.5 * joint.shaft_inertia * alpha_dot**2 + 0.5 * link.hub_inertia * beta_dot**2
            if i > 0:
                m_joint = joint.motor_mass + link.hub_mass
                T += 0.5 * m_joint * ca.sumsqr(v_origin)
                V += p.gravity * m_joint * origin[1]
            if lay.psi is not None:
                V += 0.5 * joint.stiffness * psi**2
                Q_damp[lay.psi] -= joint.damping * psi_dot

            # beam (paper eq. 6): in the hub frame a point at x is at (a, w) with
            # a = r_h + x - delta(x); its velocity there is
            # v_origin + (a_dot - w beta_dot, w_dot + a beta_dot).
            n_el = link.n_elements
            l_el = link.length / max(n_el, 1)
            xg, wg = fem.gauss_points(l_el, n_gauss)
            N_g = fem.shape_functions(xg, l_el)
            G_g = [fem.partial_foreshortening_matrix(xk, l_el) for xk in xg]
            G_full = fem.foreshortening_matrix(l_el)
            nodal = [ca.SX(0.0)] * 2 + [q[k] for k in lay.elastic]        # root clamped
            nodal_dot = [ca.SX(0.0)] * 2 + [qd[k] for k in lay.elastic]
            delta_root, delta_root_dot = ca.SX(0.0), ca.SX(0.0)
            m_a, m_w = 0.0, 0.0     # first moments int rho a dx, int rho w dx (gravity)
            for e in range(max(n_el, 1)):
                if n_el:
                    d = ca.vertcat(*nodal[2 * e: 2 * e + 4])
                    dd = ca.vertcat(*nodal_dot[2 * e: 2 * e + 4])
                else:
                    d = dd = ca.SX.zeros(4)
                axial0 = link.hub_radius + e * l_el
                for k in range(n_gauss):
                    w, w_dot = ca.dot(ca.DM(N_g[k]), d), ca.dot(ca.DM(N_g[k]), dd)
                    a, a_dot = axial0 + xg[k], ca.SX(0.0)
                    if p.stiffening and n_el:
                        Gd = ca.mtimes(ca.DM(G_g[k]), d)
                        a = a - delta_root - 0.5 * ca.dot(Gd, d)
                        a_dot = -delta_root_dot - ca.dot(Gd, dd)
                    m = link.mass_per_length * wg[k]
                    T += 0.5 * m * ((v_origin[0] + a_dot - w * beta_dot) ** 2
                                    + (v_origin[1] + w_dot + a * beta_dot) ** 2)
                    m_a, m_w = m_a + m * a, m_w + m * w
                for xk in np.linspace(0.0, l_el, 5)[:-1]:
                    w = ca.dot(ca.DM(fem.shape_functions(xk, l_el)), d)
                    a = axial0 + xk
                    if p.stiffening and n_el:
                        G = ca.DM(fem.partial_foreshortening_matrix(xk, l_el))
                        a = a - delta_root - 0.5 * ca.bilin(G, d, d)
                    draw.append(origin + a * ex + w * ey)
                    draw_link.append(i)
                if n_el:
                    V += 0.5 * link.EI * ca.bilin(ca.DM(fem.stiffness_matrix(l_el)), d, d)
                    if p.stiffening:
                        Gd = ca.mtimes(ca.DM(G_full), d)
                        delta_root = delta_root + 0.5 * ca.dot(Gd, d)
                        delta_root_dot = delta_root_dot + ca.dot(Gd, dd)
            m_link = link.mass_per_length * link.length
            V += p.gravity * (m_link * origin[1] + ca.sin(beta) * m_a + ca.cos(beta) * m_w)

            # structural (Rayleigh) damping on this link's nodal coordinates
            if n_el and (_nonzero(link.rayleigh_mass) or _nonzero(link.rayleigh_stiffness)):
                qd_el = qd[list(lay.elastic)]
                Q_damp[list(lay.elastic)] -= (
                    link.rayleigh_mass * link.mass_per_length
                    * ca.mtimes(ca.DM(_assemble(fem.mass_matrix(l_el), n_el)), qd_el)
                    + link.rayleigh_stiffness * link.EI
                    * ca.mtimes(ca.DM(_assemble(fem.stiffness_matrix(l_el), n_el)), qd_el))

            # tip: next joint axis (paper eq. 2, 19)
            w_tip, s_tip = nodal[-2], nodal[-1]
            w_tip_dot, s_tip_dot = nodal_dot[-2], nodal_dot[-1]
            a_tip = link.hub_radius + link.length - delta_root
            origin = origin + a_tip * ex + w_tip * ey
            v_origin = v_origin + ca.vertcat(-delta_root_dot - w_tip * beta_dot,
                                             w_tip_dot + a_tip * beta_dot)
            draw.append(origin)
            draw_link.append(i)
            tips.append(w_tip)
            beta_prev = beta
            if p.tip_slope_coupling:
                phi, phi_dot = beta + s_tip, beta_dot + s_tip_dot
            else:
                phi, phi_dot = beta, beta_dot

        # payload: translation of the tip, rotation with the tip slope (paper eqs. 20, 21)
        T += 0.5 * p.payload.mass * ca.sumsqr(v_origin)
        T += 0.5 * p.payload.inertia * (beta_dot + s_tip_dot) ** 2
        V += p.gravity * p.payload.mass * origin[1]

        B = np.zeros((self.nq, self.nu))
        for j, lay in enumerate(self._layout):
            B[lay.theta, j] = 1.0
        self.input_matrix = B
        outputs = {"tip_deflection": ca.vertcat(*tips), "end_effector": origin,
                   "joint_positions": ca.horzcat(*joints_xy), "hub_angles": ca.vertcat(*hub_angles),
                   "centerline": ca.horzcat(*draw)}
        self.centerline_link = np.asarray(draw_link)
        return T, V, Q_damp, outputs

    def _make_functions(self, q: ca.SX, qd: ca.SX, u: ca.SX, T: ca.SX, V: ca.SX, Q_damp: ca.SX,
                        outputs: dict) -> None:
        """Lagrange's equations from ``T`` and ``V`` (paper eq. 17) and the public Functions."""
        x = ca.vertcat(q, qd)
        M, f = lagrange_equations(q, qd, u, T, V, Q_damp, self.input_matrix)
        # M is symmetric positive definite: an unpivoted LDL^T written out in SX (with the common
        # subexpressions of M and f shared) is ~1/3 fewer instructions than ca.solve's symbolic QR
        # and stays an SX expression, callable on numbers, SX and MX (benchmarks/rhs_eval.py)
        M_cse, f_cse = ca.cse([M, f])
        qdd = spd_solve(M_cse, f_cse)

        self._sym = {"q": q, "qd": qd, "u": u, "x": x, "T": T, "V": V, "M": M, "f": f, "Q_damp": Q_damp}
        self.mass_matrix = ca.Function("mass_matrix", [q], [M], ["q"], ["M"])
        self.force = ca.Function("force", [x, u], [f], ["x", "u"], ["f"])
        self.ode = ca.Function("ode", [x, u], [ca.vertcat(qd, qdd)], ["x", "u"], ["xdot"])
        self.energy = ca.Function("energy", [x], [T + V], ["x"], ["E"])
        self.kinetic_energy = ca.Function("kinetic_energy", [x], [T], ["x"], ["T"])
        self.potential_energy = ca.Function("potential_energy", [x], [V], ["x"], ["V"])
        self.tip_deflection = ca.Function("tip_deflection", [x], [outputs["tip_deflection"]], ["x"], ["w_tip"])
        self.end_effector = ca.Function("end_effector", [x], [outputs["end_effector"]], ["x"], ["xy"])
        self.joint_positions = ca.Function("joint_positions", [x], [outputs["joint_positions"]], ["x"], ["xy"])
        self.hub_angles = ca.Function("hub_angles", [x], [outputs["hub_angles"]], ["x"], ["beta"])
        self.centerline = ca.Function("centerline", [x], [outputs["centerline"]], ["x"], ["xy"])

    # ------------------------------------------------------------------
    def symbols(self) -> dict[str, ca.SX]:
        """The SX symbols and expressions the functions are built from.

        Keys: ``q``, ``qd``, ``u``, ``x`` (symbols), ``T``, ``V`` (energies),
        ``M`` (mass matrix), ``f`` (right-hand side of ``M qddot = f``),
        ``Q_damp`` (the damping forces, part of ``f``).
        """
        return dict(self._sym)

    def rest_state(self, theta: "np.ndarray | list[float] | None" = None) -> np.ndarray:
        """State at rest with shaft angles ``theta`` and zero deflections.

        Parameters
        ----------
        theta : array_like of shape (N,), optional
            Shaft angles [rad]; zeros by default.  Exactly ``(N,)``: a 2-D
            array or a scalar is refused, not flattened.

        Returns
        -------
        numpy.ndarray (nx,)
        """
        from ._validate import real_array

        x = np.zeros(self.nx)
        if theta is not None:
            x[self.theta_indices] = real_array("theta", theta, (self.nu,),
                                               shape_text=f"({self.nu},) (shaft angles [rad], one per joint)")
        return x

    def summary(self) -> str:
        """Human-readable description: sizes, coordinates and parameters."""
        p = self.params
        lines = [
            f"FlexibleManipulator: {p.n_links} link(s), nq = {self.nq}, nx = {self.nx}, nu = {self.nu}",
            f"  gravity = {p.gravity} m/s^2, stiffening = {p.stiffening}, "
            f"tip_slope_coupling = {p.tip_slope_coupling}",
        ]
        for i, (link, joint) in enumerate(zip(p.links, p.joints), start=1):
            k = "rigid" if joint.rigid else f"k_t = {joint.stiffness:g} N m/rad"
            lines.append(
                f"  link {i}: L = {link.length:g} m, rho = {link.mass_per_length:g} kg/m, "
                f"EI = {link.EI:g} N m^2, {link.n_elements} element(s), r_h = {link.hub_radius:g} m, "
                f"J_h = {link.hub_inertia:g} kg m^2; joint {i}: {k}, J_s = {joint.shaft_inertia:g} kg m^2"
            )
        lines.append(f"  payload: m_L = {p.payload.mass:g} kg, J_L = {p.payload.inertia:g} kg m^2")
        lines.append("  coordinates: " + ", ".join(self.coordinate_names))
        lines.append(f"  built in {self.build_time:.3f} s")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"FlexibleManipulator(n_links={self.params.n_links}, nq={self.nq})"


def _coordinate_layout(p: ManipulatorParams) -> tuple[list[str], list[_LinkLayout]]:
    """Coordinate names of the arm ``p`` and, per link, where its coordinates sit in ``q``."""
    names: list[str] = []
    rigid_idx: list[tuple[int, int | None]] = []
    for i, joint in enumerate(p.joints, start=1):
        names.append(f"theta{i}")
        t = len(names) - 1
        psi = None
        if not joint.rigid:
            names.append(f"psi{i}")
            psi = len(names) - 1
        rigid_idx.append((t, psi))
    layout = []
    for i, (link, (t, psi)) in enumerate(zip(p.links, rigid_idx), start=1):
        start = len(names)
        for k in range(1, link.n_elements + 1):
            names += [f"w{i}_{k}", f"s{i}_{k}"]
        layout.append(_LinkLayout(t, psi, tuple(range(start, len(names)))))
    return names, layout


def lagrange_equations(q: ca.SX, qd: ca.SX, u: ca.SX, T: ca.SX, V: ca.SX, Q_damp: ca.SX,
                       B: np.ndarray) -> tuple[ca.SX, ca.SX]:
    """Lagrange's equations ``M(q) qddot = f(q, qd, u)`` from ``T`` and ``V`` (paper eq. 17).

    ``M = d2L/dqd2`` (symmetrised), ``f = B u + dL/dq - (d2L/dqd dq) qd + Q_damp``, ``L = T - V``.

    Parameters
    ----------
    q, qd, u : casadi.SX
        Coordinate, velocity and torque symbols.
    T, V, Q_damp : casadi.SX
        Kinetic and potential energy, damping forces (``nq``).
    B : numpy.ndarray
        Input matrix (``nq x nu``): generalised force ``B u``.

    Returns
    -------
    (casadi.SX, casadi.SX)
        ``M`` (nq x nq) and ``f`` (nq).
    """
    L = T - V
    dL_dqd = ca.gradient(L, qd)
    M = ca.jacobian(dL_dqd, qd)
    M = 0.5 * (M + M.T)                    # exact symmetry despite rounding in AD
    f = ca.mtimes(ca.DM(B), u) + ca.gradient(L, q) - ca.jtimes(dL_dqd, q, qd) + Q_damp
    return M, f


def _nonzero(value: "float | ca.SX") -> bool:
    """A coefficient that contributes: a symbol, or a number other than 0."""
    return isinstance(value, ca.SX) or value != 0.0


def _rotate(v: ca.SX, angle: ca.SX) -> ca.SX:
    """Rotate the planar vector ``v`` by ``angle`` (counter-clockwise)."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(c * v[0] - s * v[1], s * v[0] + c * v[1])


def _assemble(element: np.ndarray, n_el: int) -> np.ndarray:
    """Assemble identical 4x4 element matrices of a clamped-free beam (root dofs removed)."""
    full = np.zeros((2 * n_el + 2, 2 * n_el + 2))
    for e in range(n_el):
        full[2 * e: 2 * e + 4, 2 * e: 2 * e + 4] += element
    return full[2:, 2:]
