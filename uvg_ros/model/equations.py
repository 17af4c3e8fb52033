"""The biped's equations of motion, derived once with CasADi and reused everywhere.

``BipedModel(params)`` derives, symbolically (CasADi SX) and once per design:

* ``M(q)``, ``C(q, dq)`` (Coriolis, centrifugal and viscoelastic kneecap terms),
  ``G(q, a)`` (gravity on slope ``a``) of eq. (2);
* for each stance leg j: the rolling constraint ``s_j(q, X0)`` (X0 is where the foot's
  normal-angle-zero point would touch the ground), ``J_j = ds/dq^T`` and ``J_j^T dq``'s
  derivative term ``Jdot_j^T dq``;
* the explicit constrained dynamics (eqs. 3 and 15, as one KKT solve, which also
  covers massless links held by rigid-knee constraints) and the GRF ``lambda``;
  this full-coordinate form (``dynamics``) is the reference the tests hold the
  minimal-coordinate form against;
* the plastic heelstrike impact (eq. 18) for the new stance leg;
* minimal single-stance coordinates: the hip position follows from the stance foot's
  rolling constraint in closed form, so the simulator integrates the joint angles only
  and the constraint holds to rounding error by construction. Their dynamics ``rhs``
  and contact force ``grf`` come from projecting Newton-Euler onto the joint angles
  (``rhs_projected``), which keeps them a third the size of the KKT solve's and
  halves TOPT's IPOPT iterations (its Hessian is no longer the derivative of a
  symbolic 9x9 solve).

The same CasADi functions are called with NumPy arrays by the simulator and the UVG
law and with CasADi symbols by TOPT and NMPC. See ``params.py`` for conventions.
"""

from __future__ import annotations

import math
from functools import cached_property

import casadi as ca
import numpy as np

from uvg_ros.model import relabel
from uvg_ros.model.codegen import compile_functions
from uvg_ros.model.foot import Foot
from uvg_ros.model.fourbar import FourBar
from uvg_ros.model.names import (
    EVENTS,
    HIP_X,
    HIP_Y,
    JOINTS,
    KNEES,
    MOTOR_NAMES,
    TORSO,
    angle_index,
    coordinate_names,
    leg_joints,
    other_leg,
)
from uvg_ros.model.params import BipedParams


def _rot(theta, p):
    c, s = ca.cos(theta), ca.sin(theta)
    return (c * p[0] - s * p[1], s * p[0] + c * p[1])


class BipedModel:
    """Symbolic-once, numeric-fast model of one biped design."""

    #: A knee within this angle (deg) of its cap at heelstrike is on the cap: it acts as a
    #: rigid stop in the impact (``heelstrike``). 0.1 deg is the cap's own scale (a
    #: stance knee rests ~0.1 deg into it); a knee farther off is not touching it. The
    #: same rule serves the simulator and TOPT (``optim.problem.cst_impact_locks``).
    #: A wider tolerance (2 deg) would lock knees that are still flexed and extending.
    LOCK_TOLERANCE_DEG = 0.1

    def __init__(self, params: BipedParams):
        self.params = params
        self.foot = Foot.from_params(params.foot)
        self.knee = FourBar.from_params(params)
        self.has_torso = params.torso is not None
        self.n = 7 if self.has_torso else 6
        self.n_angles = self.n - JOINTS.start
        self.rigid_knees = params.knee.type == "rigid"
        self.W = relabel.full(self.n)
        self._derive()

    # ------------------------------------------------------------------ derivation
    def _derive(self):
        """Every symbolic function of the model: the Lagrangian's M, C, G and energies,
        then for each stance leg its constrained dynamics, impacts and minimal-coordinate
        forms, then the feet's lowest points."""
        n = self.n
        q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
        u, a, x0 = ca.SX.sym("u", n), ca.SX.sym("a"), ca.SX.sym("X0")
        bodies, self._knee_sym, self._tibia_angle = self._bodies(q)
        M, C, G = self._derive_lagrangian(bodies, q, dq, a)

        self.s, self.J, self.Jdot_dq = {}, {}, {}
        self.dynamics, self.impact, self.impact_locked, self.rhs = {}, {}, {}, {}
        self.reconstruct, self.grf, self.events, self.events_z = {}, {}, {}, {}
        self.rhs_jacobian = {}
        theta, dtheta = ca.SX.sym("theta", self.n_angles), ca.SX.sym("dtheta", self.n_angles)
        for leg in (1, 2):
            self._derive_stance(leg, q, dq, u, a, x0, M, C, G)
            self._derive_minimal(leg, q, theta, dtheta, u, a)
        self._derive_feet(q)

    def _derive_lagrangian(self, bodies, q, dq, a):
        """M, C (Coriolis, gravity-free forces and the kneecaps) and G of the bodies;
        sets the functions M, C, G and energy."""
        p = self.params
        kinetic, potential = 0, 0
        g = p.gravity
        for mass, inertia, pos, angle in bodies:
            pos_vec = ca.vertcat(*pos)
            vel = ca.jtimes(pos_vec, q, dq)
            kinetic += 0.5 * mass * ca.dot(vel, vel)
            if angle is not None and inertia:
                omega = ca.jtimes(angle, q, dq)
                kinetic += 0.5 * inertia * omega ** 2
            potential += mass * g * (ca.sin(a) * pos[0] + ca.cos(a) * pos[1])
        M = ca.hessian(kinetic, dq)[0]
        C = ca.jtimes(ca.mtimes(M, dq), q, dq) - ca.gradient(kinetic, q)
        cap = p.kneecap
        cap_energy = 0
        engage = math.radians(cap.engage_deg)
        for leg in (1, 2):
            k = leg_joints(leg)[1]
            depth = ca.fmax(0, engage - q[k])
            C[k] -= self._kneecap_torque(q[k], dq[k])
            cap_energy += 0.5 * cap.stiffness * depth ** 2 + 0.5 * cap.spring * (q[k] - engage) ** 2
        G = ca.gradient(potential, q)

        self.M = ca.Function("M", [q], [M], ["q"], ["M"])
        self.C = ca.Function("C", [q, dq], [C], ["q", "dq"], ["C"])
        self.G = ca.Function("G", [q, a], [G], ["q", "a"], ["G"])
        self.energy = ca.Function("energy", [q, dq, a], [kinetic, potential, cap_energy],
                                  ["q", "dq", "a"], ["T", "V", "kneecap"])
        return M, C, G

    def _derive_stance(self, leg, q, dq, u, a, x0, M, C, G):
        """Stance on ``leg`` in full coordinates: the contact constraint, the KKT
        dynamics, the impact and the impact with the knees locked on their caps."""
        n = self.n
        s_leg = self._stance_constraint(q, x0, leg)
        J = ca.jacobian(s_leg, q).T
        Jd = ca.jtimes(ca.mtimes(J.T, dq), q, dq)
        nc = s_leg.shape[0]
        kkt = ca.blockcat([[M, -J], [J.T, ca.SX.zeros(nc, nc)]])
        sol = ca.solve(kkt, ca.vertcat(u - C - G, -Jd))
        qdd, lam = sol[:n], sol[n:]
        self.s[leg] = ca.Function(f"s{leg}", [q, x0], [s_leg])
        self.J[leg] = ca.Function(f"J{leg}", [q], [J])
        self.Jdot_dq[leg] = ca.Function(f"Jdot_dq{leg}", [q, dq], [Jd])
        self.dynamics[leg] = ca.Function(f"dynamics{leg}", [q, dq, u, a], [qdd, lam],
                                         ["q", "dq", "u", "a"], ["qdd", "lam"])
        imp = ca.solve(kkt, ca.vertcat(ca.mtimes(M, dq), ca.SX.zeros(nc)))
        self.impact[leg] = ca.Function(f"impact{leg}", [q, dq], [imp[:n], imp[n:]],
                                       ["q", "dq_minus"], ["dq_plus", "impulse"])
        if not self.rigid_knees:
            # Both knees resting on their caps act as rigid stops (see heelstrike()).
            locks = ca.SX.zeros(n, len(KNEES))
            for col, k in enumerate(KNEES):
                locks[k, col] = 1
            A = ca.horzcat(J, locks)
            kkt_l = ca.blockcat([[M, -A], [A.T, ca.SX.zeros(nc + 2, nc + 2)]])
            imp_l = ca.solve(kkt_l, ca.vertcat(ca.mtimes(M, dq), ca.SX.zeros(nc + 2)))
            self.impact_locked[leg] = ca.Function(
                f"impact_locked{leg}", [q, dq], [imp_l[:n], imp_l[n:]],
                ["q", "dq_minus"], ["dq_plus", "impulse"])

    def _derive_minimal(self, leg, q, theta, dtheta, u, a):
        """Stance on ``leg`` in minimal coordinates z = (theta, dtheta): the hip from the
        stance foot's closure (X0 = 0), the right-hand side, contact force, guards."""
        hip_xy = self._hip_from_stance(theta, leg)
        dhip = ca.jtimes(hip_xy, theta, dtheta)
        q_r, dq_r = ca.vertcat(hip_xy, theta), ca.vertcat(dhip, dtheta)
        z = ca.vertcat(theta, dtheta)
        # The projected form, not the KKT solve in minimal coordinates: the same
        # dynamics (test_model and test_compiled_sim check them against
        # ``dynamics``) in a third of the operations, and the one expression the
        # simulator, the reference integrator, TOPT and NMPC all use.
        dz_r, lam_r = self.rhs_projected[leg](z, u, a)
        self.rhs[leg] = ca.Function(f"rhs{leg}", [z, u, a], [dz_r], ["z", "u", "a"],
                                    ["dz"], {"cse": True})
        self.grf[leg] = ca.Function(f"grf{leg}", [z, u, a], [lam_r], ["z", "u", "a"],
                                    ["lam"], {"cse": True})
        self.reconstruct[leg] = ca.Function(f"reconstruct{leg}", [z], [q_r, dq_r],
                                            ["z"], ["q", "dq"])
        self.events[leg] = ca.Function(f"events{leg}", [q], [self._event_values(q, leg)])
        self.events_z[leg] = ca.Function(f"events_z{leg}", [z], [self.events[leg](q_r)],
                                         ["z"], ["events"])
        dz = self.rhs[leg](z, u, a)
        self.rhs_jacobian[leg] = ca.Function(f"rhs_jacobian{leg}", [z, u, a],
                                             [ca.jacobian(dz, z)], ["z", "u", "a"], ["jac"])

    @cached_property
    def double_support(self) -> ca.Function:
        """``(q, dq, u, a) -> (qdd, lam)``: the dynamics in full coordinates with both
        feet's rolling constraints (eq. 2 with J = [J_1 J_2]), one KKT solve; ``lam`` =
        [t_1, n_1, t_2, n_2] (N: each foot's tangential and normal force; then, for
        rigid knees, their two constraint torques).
        Standing and the double-support phase use it; X0 does not enter (J does not
        depend on it)."""
        n = self.n
        q, dq, u, a = (ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("u", n),
                       ca.SX.sym("a"))
        # Rigid knees: each leg's J ends with the same two knee rows; keep them once.
        J1, J2 = self.J[1](q), self.J[2](q)
        Jd1, Jd2 = self.Jdot_dq[1](q, dq), self.Jdot_dq[2](q, dq)
        J = ca.horzcat(J1[:, :2], J2[:, :2], J1[:, 2:])
        Jd = ca.vertcat(Jd1[:2], Jd2[:2], Jd1[2:])
        nc = J.shape[1]
        kkt = ca.blockcat([[self.M(q), -J], [J.T, ca.SX.zeros(nc, nc)]])
        sol = ca.solve(kkt, ca.vertcat(u - self.C(q, dq) - self.G(q, a), -Jd))
        return ca.Function("double_support", [q, dq, u, a], [sol[:n], sol[n:]],
                           ["q", "dq", "u", "a"], ["qdd", "lam"])

    def _derive_feet(self, q):
        """Lowest point of each leg's foot (x, y) and, keyed by the stance leg, the
        Jacobian of the swing foot's lowest point (its velocity at lift-off)."""
        self.foot_point = {}
        self.swing_foot_jacobian = {}
        for leg in (1, 2):
            point = ca.vertcat(*self._lowest_point(q, leg))
            self.foot_point[leg] = ca.Function(f"foot_point{leg}", [q], [point])
            self.swing_foot_jacobian[other_leg(leg)] = ca.Function(
                f"swing_foot_jacobian{other_leg(leg)}", [q], [ca.jacobian(point, q)])

    def _kneecap_torque(self, theta_k, dtheta_k):
        """Torque (N m, flexion positive) of a knee's kneecap and spring at flexion
        ``theta_k`` (rad) and rate ``dtheta_k`` (rad/s); symbolic."""
        cap = self.params.kneecap
        engage = math.radians(cap.engage_deg)
        depth = ca.fmax(0, engage - theta_k)
        # Hunt-Crossley: damping grows with depth, so the torque is continuous at
        # contact and smooth while engaged; the cap pushes, never pulls.
        torque = ca.fmax(0, depth * (cap.stiffness - cap.damping * dtheta_k))
        # An optional knee spring pulls the knee back towards the cap (conservative).
        return torque - cap.spring * (theta_k - engage)

    @cached_property
    def rhs_projected(self) -> dict:
        """Per stance leg, ``(z, u, a) -> (dz, lam)``: the single-stance dynamics and
        the contact force (N, [tangential, normal]); ``rhs`` and ``grf`` are its two
        outputs and the compiled simulator generates C from it.

        The hip follows from the rolling constraint, so the body positions p_i(theta)
        are functions of the free joint angles alone; projecting Newton-Euler onto them
        (Kane's form) gives ``M_r thdd = T^T u + tau_cap - sum_i m_i J_i^T (Jdot_i thd
        + g_i)`` with ``M_r = sum_i m_i J_i^T J_i + I_i Jw_i^T Jw_i`` (free x free, SPD),
        and the contact force is the bodies' momentum rate minus gravity, the hip rows
        of the KKT system (J's hip rows are the identity). Rigid knees are not free and
        keep zero acceleration, as their constraint rows impose. The expressions are
        about a third of the KKT solve's (``dynamics``); tests check both agree to
        rounding.
        """
        na, n = self.n_angles, self.n
        z, u, a = ca.SX.sym("z", 2 * na), ca.SX.sym("u", n), ca.SX.sym("a")
        theta, dtheta = z[:na], z[na:]
        free = [i for i in range(na) if not (self.rigid_knees and i + JOINTS.start in KNEES)]
        th_free, dth_free = theta[free], dtheta[free]
        gravity = self.params.gravity * ca.vertcat(ca.sin(a), ca.cos(a))
        out = {}
        for leg in (1, 2):
            q = ca.vertcat(self._hip_from_stance(theta, leg), theta)
            bodies, _, _ = self._bodies(q)
            # Generalised forces on the angles: T^T u (T = dq/dtheta) and the kneecaps.
            force = ca.mtimes(ca.jacobian(q, theta).T, u)
            for k in KNEES:
                force[angle_index(k)] += self._kneecap_torque(q[k], dtheta[angle_index(k)])
            mass_r = ca.SX.zeros(len(free), len(free))
            rhs = force[free]
            linear = []
            for mass, inertia, pos, angle in bodies:
                if angle is not None and inertia:
                    jw = ca.jacobian(angle, th_free)
                    mass_r += inertia * ca.mtimes(jw.T, jw)
                if not mass:
                    continue
                jac = ca.jacobian(ca.vertcat(*pos), th_free)
                bias = ca.jtimes(ca.mtimes(jac, dth_free), th_free, dth_free)
                mass_r += mass * ca.mtimes(jac.T, jac)
                rhs -= mass * ca.mtimes(jac.T, bias + gravity)
                linear.append((mass, jac, bias))
            acc_free = ca.solve(mass_r, rhs)
            acc = ca.SX.zeros(na)
            for i, j in enumerate(free):
                acc[j] = acc_free[i]
            lam = -u[:2]
            for mass, jac, bias in linear:
                lam += mass * (ca.mtimes(jac, acc_free) + bias + gravity)
            out[leg] = ca.Function(f"rhs_projected{leg}", [z, u, a],
                                   [ca.vertcat(dtheta, acc), lam], ["z", "u", "a"],
                                   ["dz", "lam"], {"cse": True})
        return out

    def _bodies(self, q):
        """The rigid bodies at configuration ``q`` (symbolic): a list of (mass, inertia,
        com position (x, y), angle or None), and each leg's knee point and tibia angle."""
        p = self.params
        hip = (q[HIP_X], q[HIP_Y])
        bodies = [(p.hip_mass, 0.0, hip, None)]  # (mass, inertia, position, angle)
        knees, tibia_angles = {}, {}
        for leg in (1, 2):
            f, k = leg_joints(leg)
            th_f, th_k = q[f], q[k]
            th_t = th_f - th_k
            femur_com = _add(hip, _rot(th_f, (0.0, -p.femur.com)))
            knee = _add(hip, _rot(th_f, self.knee.tibia_origin(th_k, ca)))
            tibia_com = _add(knee, _rot(th_t, (0.0, -p.tibia.com)))
            bodies.append((p.femur.mass, p.femur.inertia, femur_com, th_f))
            bodies.append((p.tibia.mass, p.tibia.inertia, tibia_com, th_t))
            knees[leg], tibia_angles[leg] = knee, th_t
        if self.has_torso:
            th_c = q[TORSO]
            torso_com = _add(hip, (p.torso.com * ca.cos(th_c), p.torso.com * ca.sin(th_c)))
            bodies.append((p.torso.mass, p.torso.inertia, torso_com, th_c))
        return bodies, knees, tibia_angles

    def _foot_contact(self, q, leg, clamp):
        """World contact point of leg's foot for the ground normal (beta, point)."""
        th_t = self._tibia_angle[leg]
        beta = -math.pi / 2 - th_t
        if clamp:
            lo, hi = self.foot.beta_range
            beta = ca.fmin(ca.fmax(beta, lo), hi)
        local = self.foot.contact_point(beta, ca)
        world = _add(self._knee_sym[leg], _rot(th_t, local))
        return beta, world

    def _stance_constraint(self, q, x0, leg):
        beta, (cx, cy) = self._foot_contact(q, leg, clamp=False)
        rows = [cx - x0 - self.foot.arc_length(beta, ca), cy]
        if self.rigid_knees:
            rows += [q[k] for k in KNEES]
        return ca.vertcat(*rows)

    def _lowest_point(self, q, leg):
        _, (x, y) = self._foot_contact(q, leg, clamp=True)
        return x, y

    def _hip_from_stance(self, theta, leg):
        """Hip (x, y) that makes the stance constraint hold with X0 = 0."""
        q = ca.vertcat(0, 0, theta)
        f, k = leg_joints(leg)
        th_t = q[f] - q[k]
        beta = -math.pi / 2 - th_t
        lx, ly = _rot(th_t, self.foot.contact_point(beta, ca))
        knee_x = self.foot.arc_length(beta, ca) - lx
        knee_y = -ly
        ox, oy = _rot(q[f], self.knee.tibia_origin(q[k], ca))
        return ca.vertcat(knee_x - ox, knee_y - oy)

    def _event_values(self, q, leg):
        """The event vector of stance ``leg``, components named by ``names.EVENTS``."""
        sw_x, sw_y = self._lowest_point(q, other_leg(leg))
        beta, (st_x, _) = self._foot_contact(q, leg, clamp=False)
        values = {"swing_height": sw_y, "swing_ahead": sw_x - st_x, "hip_height": q[HIP_Y],
                  "stance_knee": q[leg_joints(leg)[1]], "stance_normal": beta}
        return ca.vertcat(*(values[name] for name in EVENTS))

    # ------------------------------------------------------------------ numeric helpers
    @cached_property
    def fast(self) -> dict:
        """Compiled versions of the simulator's hot functions (see codegen.py), keyed
        (name, leg): rhs, grf, events_z, reconstruct."""
        functions = {}
        for leg in (1, 2):
            for name in ("rhs", "grf", "events_z", "reconstruct"):
                functions[(name, leg)] = getattr(self, name)[leg]
        return compile_functions(functions, "biped")

    @cached_property
    def fast_kinematics(self) -> dict:
        """Compiled versions of what each impact needs, keyed (name, leg; 0 for both):
        M, J, kinetic (q, dq -> J), s, foot_point, swing_foot_jacobian."""
        q, dq = ca.SX.sym("q", self.n), ca.SX.sym("dq", self.n)
        functions = {("M", 0): self.M,
                     ("kinetic", 0): ca.Function("kinetic", [q, dq],
                                                 [self.energy(q, dq, 0.0)[0]])}
        for leg in (1, 2):
            functions[("J", leg)] = self.J[leg]
            functions[("s", leg)] = self.s[leg]
            functions[("foot_point", leg)] = self.foot_point[leg]
            functions[("swing_foot_jacobian", leg)] = self.swing_foot_jacobian[leg]
        return compile_functions(functions, "kinematics")

    @cached_property
    def actuation(self) -> np.ndarray:
        """B (n x 4): motor torques (N m, ``MOTOR_NAMES`` order) -> generalised forces.
        Hip motors react on the torso when there is one (eq. 13)."""
        B = np.zeros((self.n, len(MOTOR_NAMES)))
        for col, (f, k) in enumerate((leg_joints(1), leg_joints(2))):
            B[f, 2 * col] = 1.0
            B[k, 2 * col + 1] = 1.0
            if self.has_torso:
                B[TORSO, 2 * col] = -1.0
        return B

    def joint_rates(self, dq) -> np.ndarray:
        """Relative joint velocities (rad/s) of the four motors (``MOTOR_NAMES`` order);
        the same B^T that maps torques to generalised forces, so power = tau . omega."""
        return self.actuation.T @ np.asarray(dq, dtype=float)

    @cached_property
    def section_mask(self) -> np.ndarray:
        """Which entries of the minimal state are degrees of freedom (rigid knees are
        held at zero by their constraint and are not)."""
        free = np.ones(self.n_angles, bool)
        if self.rigid_knees:
            free[[angle_index(k) for k in KNEES]] = False
        return np.concatenate([free, free])

    def heelstrike(self, q, dq_minus, new_leg, lock_kneecaps=True, external=None):
        """Plastic impact (eq. 18) of ``new_leg``'s foot; returns (dq_plus, impulse).

        ``external``: a generalised impulse (n,) applied in the same instant (a push;
        ``model.push``), with ``new_leg`` the foot that stays on the ground.

        With ``lock_kneecaps`` a knee on its kneecap (flexion at most LOCK_TOLERANCE_DEG
        above the cap's engage angle, hyperextended ones included) acts as a rigid stop
        during the impact when the impulse presses it into the cap (a stiff cap's
        contact is shorter than the impact); a stop that would pull is released (tried
        in turn). A knee farther from its cap is free in the impact.
        """
        M = self.mass_matrix(q)
        J = self.jacobian(q, new_leg)
        engage = math.radians(self.params.kneecap.engage_deg + self.LOCK_TOLERANCE_DEG)
        candidates = []
        if lock_kneecaps and not self.rigid_knees:
            candidates = [k for k in KNEES if q[k] <= engage]
        while True:
            rows = [J] + [np.eye(self.n)[:, [k]] for k in candidates]
            A = np.hstack(rows)
            nc = A.shape[1]
            kkt = np.block([[M, -A], [A.T, np.zeros((nc, nc))]])
            momentum = M @ dq_minus if external is None else M @ dq_minus + external
            sol = np.linalg.solve(kkt, np.concatenate([momentum, np.zeros(nc)]))
            dq_plus, impulse = sol[:self.n], sol[self.n:]
            # A cap impulse pushes flexion positive; a negative one would pull.
            pulling = [k for k, imp in zip(candidates, impulse[J.shape[1]:], strict=True)
                       if imp < 0]
            if not pulling:
                return dq_plus, impulse[:J.shape[1]]
            candidates = [k for k in candidates if k not in pulling]

    def state_from_reduced(self, z, leg, x0=0.0):
        q, dq = self.fast[("reconstruct", leg)](z)
        q = np.array(q, dtype=float)
        q[HIP_X] += x0
        return q, np.asarray(dq, dtype=float)

    def reduced_from_state(self, q, dq):
        """Minimal state z = [joint angles, joint rates] of full state (q, dq)."""
        return np.concatenate([q[JOINTS], dq[JOINTS]])

    def total_energy(self, q, dq, a) -> float:
        t, v, cap = self.energy(q, dq, a)
        return float(t) + float(v) + float(cap)

    def mass_matrix(self, q) -> np.ndarray:
        return np.asarray(self.fast_kinematics[("M", 0)](q))

    def jacobian(self, q, leg) -> np.ndarray:
        return np.asarray(self.fast_kinematics[("J", leg)](q))

    def kinetic_energy(self, q, dq) -> float:
        """Kinetic energy (J) at full state (q, dq)."""
        return float(np.ravel(np.asarray(self.fast_kinematics[("kinetic", 0)](q, dq)))[0])

    def gravity(self, q, a) -> np.ndarray:
        return np.asarray(self.G(q, a)).ravel()

    def contact_x0(self, q, leg) -> float:
        """X0 that makes leg's rolling constraint hold at configuration q."""
        return float(np.ravel(np.asarray(self.fast_kinematics[("s", leg)](q, 0.0)))[0])

    def joint_names(self) -> list[str]:
        """Names of the n full coordinates (``names.COORDINATES``)."""
        return list(coordinate_names(self.n))


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1])
