"""The compiled single-stance integrator: one call into C per phase of single stance.

Design. A phase (single stance under held torques, up to an end time or the first
guard crossing) is integrated inside one C call: ``hybrid_dop853.c``, a small
hand-written driver, runs SciPy's DOP853 (Dormand-Prince 8(5,3): the same step, error
norm, step-size control, initial step and 7th-order dense output, its coefficient
tables written into the C source from ``scipy.integrate._ivp.dop853_coefficients``),
checks every watched guard at each step's end, and locates the first downward crossing
with SciPy's Brent iteration on the dense output (xtol = rtol = 4 eps). It calls
CasADi-generated C for the model: the right-hand side, the guard signals with the
contact force, and the full-state reconstruction. The recording grid is filled from the
dense output in C, and a controller that offers a compiled law (``compiled_law``:
stance -> compiled CasADi function of (q, dq)'s leading coordinates -> four torques) is
evaluated in C too, held over its period or continuously. Python keeps what happens
once a step: classifying a touchdown, the impact and the leg switch.

Why this and not CasADi's fixed-substep integrators: an explicit RK with error
control gives the accuracy the reference path has (rtol 1e-9) without a step bound to
state and tune per design, and DOP853 makes the compiled path the reference path's
method: both integrate the same right-hand side (``BipedModel.rhs_projected``, the
model's ``rhs``), one in generated C and one through CasADi's evaluator, so they differ
by rounding and by where each locates its events, which the tests bound. The driver
is one translation unit with the generated functions, compiled -O2 (no -ffast-math:
IEEE arithmetic as in NumPy); the cache name hashes the generated functions, the
driver source, the tableau and the flags.

The boundary checks itself: ctypes mirrors the driver's ``problem`` and ``run`` structs
by hand, so the driver reports its struct sizes, every field's offset, its array bounds
and outcome codes (``uvg_layout_*``), and loading compares them with the mirror
(``check_layout``): a field changed on one side only is a ``LayoutMismatch`` naming it,
not a call that reads memory at the wrong place.

Guards are passed as (signal index, sign, limit) triples of ``events.Guard``, the
signals built from ``events.stance_signals`` on CasADi symbols, so the C arithmetic is
``Guard.value``'s.
"""

from __future__ import annotations

import ctypes
import math
import weakref
from importlib import resources

import casadi as ca
import numpy as np

from uvg_ros.model.cache import cache_file, scipy_version
from uvg_ros.model.codegen import CompiledFunction, compile_library
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import HIP_X, KNEES, angle_index
from uvg_ros.sim.events import Guard, Signals, stance_signals

#: Outcomes of one call (the C enum; ``check_layout`` compares the codes).
OUTCOMES = ("REACHED", "GUARD", "START_VIOLATION", "NONFINITE_RHS", "NONFINITE_STATE",
            "NONFINITE_TORQUE", "STEP_TOO_SMALL")
REACHED, GUARD, START_VIOLATION, NONFINITE_RHS, NONFINITE_STATE, NONFINITE_TORQUE, \
    STEP_TOO_SMALL = range(len(OUTCOMES))

SIGNALS = Signals._fields
FLAGS = ("-O2",)
_NZ_MAX, _NQ_MAX, _NG_MAX = 16, 8, 8


TABLEAU_HEADER = "/* SciPy's DOP853 tableau (scipy.integrate._ivp.dop853_coefficients) */\n"


def tableau_source() -> str:
    """C definitions of SciPy's DOP853 coefficients (exact: shortest round-trip reprs),
    kept in the design cache per SciPy version: importing scipy.integrate to read them
    took ~0.6 s of every simulator's start (of biped_sim's ~1.9 s to its first state)."""
    return cache_file("dop853_tableau", scipy_version()).get_or_make(
        _tableau_from_scipy, _tableau_from_record, lambda source: source)


def _tableau_from_record(source) -> str | None:
    """The cached tableau if it is one whole (its header and its last closing brace)."""
    if isinstance(source, str) and source.startswith(TABLEAU_HEADER) \
            and source.endswith("};\n"):
        return source
    return None


def _tableau_from_scipy() -> str:
    from scipy.integrate._ivp import dop853_coefficients as dop
    from scipy.integrate._ivp.rk import DOP853

    def array(name, values):
        values = np.asarray(values, float)
        if values.ndim == 1:
            body = ", ".join(repr(float(v)) for v in values)
            return f"static const double {name}[{len(values)}] = {{{body}}};\n"
        rows = ",\n    ".join("{" + ", ".join(repr(float(v)) for v in row) + "}"
                              for row in values)
        rows_n, cols_n = values.shape
        return f"static const double {name}[{rows_n}][{cols_n}] = {{\n    {rows}}};\n"

    return (TABLEAU_HEADER
            + f"#define DOP_N_STAGES {dop.N_STAGES}\n"
            f"#define DOP_N_STAGES_EXTENDED {dop.N_STAGES_EXTENDED}\n"
            f"#define DOP_INTERPOLATOR_POWER {dop.INTERPOLATOR_POWER}\n"
            f"#define DOP_ERROR_ORDER {DOP853.error_estimator_order}\n"
            + array("DOP_A", dop.A) + array("DOP_B", dop.B) + array("DOP_C", dop.C)
            + array("DOP_E3", dop.E3) + array("DOP_E5", dop.E5) + array("DOP_D", dop.D))


def driver_source() -> str:
    """The C driver as compiled: the tableau, then ``hybrid_dop853.c``."""
    return tableau_source() + resources.files("uvg_ros.sim").joinpath(
        "hybrid_dop853.c").read_text()


class _CFun(ctypes.Structure):
    _fields_ = [("fn", ctypes.c_void_p), ("iw", ctypes.c_void_p), ("w", ctypes.c_void_p)]


class _Problem(ctypes.Structure):
    _fields_ = [("rhs", _CFun), ("flow", _CFun), ("reconstruct", _CFun), ("law", _CFun),
                ("actuation", ctypes.c_void_p),
                ("nz", ctypes.c_int), ("nq", ctypes.c_int), ("hip_x", ctypes.c_int),
                ("slope", ctypes.c_double), ("rtol", ctypes.c_double),
                ("atol", ctypes.c_double), ("max_step", ctypes.c_double),
                ("n_guards", ctypes.c_int), ("n_checked", ctypes.c_int),
                ("guard_signal", ctypes.c_void_p), ("guard_sign", ctypes.c_void_p),
                ("guard_limit", ctypes.c_void_p),
                ("n_kinks", ctypes.c_int), ("kink_angle", ctypes.c_int * 2),
                ("kink_rate", ctypes.c_int * 2), ("engage", ctypes.c_double),
                ("stiffness", ctypes.c_double), ("damping", ctypes.c_double)]


class _Run(ctypes.Structure):
    _fields_ = [("t", ctypes.c_double), ("t_end", ctypes.c_double),
                ("t_limit", ctypes.c_double), ("x0", ctypes.c_double),
                ("z", ctypes.c_void_p), ("tau", ctypes.c_void_p),
                ("period", ctypes.c_double), ("t_update", ctypes.c_double),
                ("h_next", ctypes.c_double), ("record_dt", ctypes.c_double),
                ("samples", ctypes.c_void_p),
                ("capacity", ctypes.c_int), ("count", ctypes.c_int),
                ("guard", ctypes.c_int), ("t_fail", ctypes.c_double),
                ("signals", ctypes.c_double * len(SIGNALS)),
                ("evaluations", ctypes.c_long), ("steps", ctypes.c_long),
                ("rejected", ctypes.c_long), ("q", ctypes.c_void_p), ("dq", ctypes.c_void_p)]


def sample_row(n: int) -> int:
    """Length of a recorded sample of a model of ``n`` coordinates: t, q, dq, tau, lam
    (the C driver's NSAMPLE)."""
    return 1 + 2 * n + 4 + 2


class LayoutMismatch(RuntimeError):
    """The compiled driver's structs or constants are not what this module mirrors."""


def expected_layout() -> dict[str, int]:
    """The C driver's layout as the ctypes mirror above has it, in the driver's names
    (``uvg_layout_*`` in ``hybrid_dop853.c``): sizes, field offsets, bounds, outcomes.
    ``uvg_int`` is CasADi's casadi_int, the int64 work arrays of ``CompiledFunction``."""
    layout = {"sizeof(uvg_int)": ctypes.sizeof(ctypes.c_int64)}
    for name, struct in (("cfun", _CFun), ("problem", _Problem), ("run", _Run)):
        layout[f"sizeof({name})"] = ctypes.sizeof(struct)
        for field_name, *_ in struct._fields_:
            layout[f"{name}.{field_name}"] = getattr(struct, field_name).offset
    layout.update({"NZ_MAX": _NZ_MAX, "NQ_MAX": _NQ_MAX, "NSIG": len(SIGNALS),
                   "NG_MAX": _NG_MAX, "NSAMPLE(0)": sample_row(0),
                   "NSAMPLE(1)": sample_row(1)})
    layout.update({name: code for code, name in enumerate(OUTCOMES)})
    return layout


def driver_layout(lib) -> dict[str, int]:
    """The layout the compiled driver ``lib`` reports (its ``uvg_layout_*`` functions)."""
    lib.uvg_layout_count.restype = ctypes.c_int
    lib.uvg_layout_name.argtypes = lib.uvg_layout_value.argtypes = [ctypes.c_int]
    lib.uvg_layout_name.restype = ctypes.c_char_p
    lib.uvg_layout_value.restype = ctypes.c_long
    return {lib.uvg_layout_name(i).decode(): int(lib.uvg_layout_value(i))
            for i in range(lib.uvg_layout_count())}


def check_layout(lib) -> None:
    """Raise LayoutMismatch, naming every entry that differs, unless the driver's
    layout is the one ``expected_layout`` mirrors."""
    actual, expected = driver_layout(lib), expected_layout()
    wrong = [f"{name}: C {actual.get(name, 'absent')}, ctypes {expected.get(name, 'absent')}"
             for name in sorted(set(actual) | set(expected))
             if actual.get(name) != expected.get(name)]
    if wrong:
        raise LayoutMismatch("uvg_ros.sim.compiled does not mirror hybrid_dop853.c "
                             f"(update the ctypes structs or constants): {'; '.join(wrong)}")


def _cfun(fn: CompiledFunction) -> _CFun:
    return _CFun(ctypes.cast(fn._call, ctypes.c_void_p).value, fn._iw.ctypes.data,
                 fn._w.ctypes.data)


def flow_functions(model: BipedModel) -> dict:
    """The generated functions of the driver, keyed (name, stance leg): ``rhs`` (z, u, a)
    -> dz; ``flow`` (z, u, a) -> (dz, the Signals vector, lam [tangential, normal] N);
    ``reconstruct`` z -> (q, dq) with X0 = 0."""
    na, n = model.n_angles, model.n
    z, u, a = ca.SX.sym("z", 2 * na), ca.SX.sym("u", n), ca.SX.sym("a")
    out = {}
    for leg in (1, 2):
        dz, lam = model.rhs_projected[leg](z, u, a)
        events = model.events_z[leg](z)
        signals = stance_signals([events[i] for i in range(events.numel())], z,
                                 [lam[0], lam[1]], leg)
        out[("rhs", leg)] = ca.Function(f"sim_rhs{leg}", [z, u, a], [dz], {"cse": True})
        out[("flow", leg)] = ca.Function(f"sim_flow{leg}", [z, u, a],
                                         [dz, ca.vertcat(*signals), lam], {"cse": True})
        q, dq = model.reconstruct[leg](z)
        out[("reconstruct", leg)] = ca.Function(f"sim_reconstruct{leg}", [z], [q, dq])
    return out


class _Library:
    """The compiled driver and one model's functions (built once per model)."""

    def __init__(self, model: BipedModel):
        if model.n_angles * 2 > _NZ_MAX or model.n > _NQ_MAX:
            raise ValueError("model too large for the compiled driver")
        self.lib, self.functions = compile_library(flow_functions(model), "hybrid",
                                                   driver_source(), FLAGS)
        if self.lib is not None:
            check_layout(self.lib)
            self.advance = self.lib.uvg_advance
            self.advance.argtypes = [ctypes.POINTER(_Problem), ctypes.POINTER(_Run)]
            self.advance.restype = ctypes.c_int


_libraries: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def library(model: BipedModel) -> _Library | None:
    """The compiled driver for ``model``, or None when no C compiler is available."""
    lib = _libraries.get(model)
    if lib is None:
        lib = _libraries[model] = _Library(model)
    return lib if lib.lib is not None else None


def compiled_law(controller, n: int | None = None) -> dict | None:
    """A controller's compiled law ({stance: CompiledFunction (q, dq) -> tau (4,)}), if
    it offers one whose functions are generated C of two inputs (the leading coordinates
    of q and dq: at most ``n``, the simulated model's, when given); else None."""
    law = getattr(controller, "compiled_law", None)
    if not law or not all(isinstance(law.get(leg), CompiledFunction) for leg in (1, 2)):
        return None
    for leg in (1, 2):
        inputs = law[leg]._inputs
        if len(inputs) != 2 or (n is not None and any(len(b) > n for b in inputs)):
            return None
    return law


class Outcome:
    """What one call ended in: ``code`` (REACHED, GUARD, ...), ``guard`` (index into the
    watched guards), ``signals`` (Signals at the returned state; None when REACHED),
    ``t_fail`` (s)."""

    __slots__ = ("code", "guard", "signals", "t_fail")

    def __init__(self, code, guard, signals, t_fail):
        self.code, self.guard, self.signals, self.t_fail = code, guard, signals, t_fail


class StanceIntegrator:
    """Integrates phases of single stance of ``model`` on ``slope`` (rad) in C.

    ``integrate`` advances the minimal state ``z`` (modified in place) of stance leg
    ``stance`` from ``t`` to ``min(t_end, t_limit)`` or the first crossing of one of
    ``watched`` (guards, the heelstrike one first), under held ``tau`` (4,) or, with
    ``law`` ({stance: compiled function}), the law's torques updated every ``period``
    s (0: continuously) starting at ``t_update``; samples every ``record_dt`` s (0:
    none) go to ``samples`` (rows [t, q (n), dq (n), tau (4), lam (2)]).
    """

    def __init__(self, model: BipedModel, slope: float, rtol: float, atol: float,
                 max_step: float, lib: _Library):
        self.model, self.lib = model, lib
        n, nz = model.n, 2 * model.n_angles
        self._actuation = np.ascontiguousarray(model.actuation, dtype=float)
        self._z = np.zeros(nz)
        self._tau = np.zeros(4)
        self._signal = np.zeros(_NG_MAX, dtype=np.intc)
        self._sign = np.zeros(_NG_MAX)
        self._limit = np.zeros(_NG_MAX)
        self.row = sample_row(n)
        self._samples = np.zeros((0, self.row))
        self._problems = {}
        for leg in (1, 2):
            f = lib.functions
            self._problems[leg] = _Problem(
                _cfun(f[("rhs", leg)]), _cfun(f[("flow", leg)]),
                _cfun(f[("reconstruct", leg)]), _CFun(None, None, None),
                self._actuation.ctypes.data, nz, n, HIP_X, float(slope), float(rtol),
                float(atol), float(max_step), 0, 0, self._signal.ctypes.data,
                self._sign.ctypes.data, self._limit.ctypes.data)
            if not model.rigid_knees:
                cap, na = model.params.kneecap, model.n_angles
                problem = self._problems[leg]
                problem.n_kinks = len(KNEES)
                for i, k in enumerate(KNEES):
                    problem.kink_angle[i] = angle_index(k)
                    problem.kink_rate[i] = na + angle_index(k)
                problem.engage = math.radians(cap.engage_deg)
                problem.stiffness, problem.damping = cap.stiffness, cap.damping
        self._run = _Run()
        self._run.z, self._run.tau = self._z.ctypes.data, self._tau.ctypes.data
        #: The full state (q, dq) at the state the last call returned (X0 applied).
        self.q, self.dq = np.zeros(n), np.zeros(n)
        self._run.q, self._run.dq = self.q.ctypes.data, self.dq.ctypes.data
        # the C call's arguments, made once (a byref per call costs as much as the call)
        self._problem_refs = {leg: ctypes.byref(p) for leg, p in self._problems.items()}
        self._run_ref = ctypes.byref(self._run)
        self._law_fn: dict = {1: None, 2: None}  # the compiled law each problem holds
        self._watched: tuple | None = None
        self._t_stop, self._stance, self._h_next = math.nan, 0, 0.0
        self._no_samples = self._samples[:0]

    def _set_guards(self, watched: tuple[Guard, ...]):
        if watched is self._watched:
            return
        if len(watched) > _NG_MAX:
            raise ValueError("too many guards for the compiled driver")
        for i, guard in enumerate(watched):
            self._signal[i] = SIGNALS.index(guard.signal)
            self._sign[i], self._limit[i] = guard.sign, guard.limit
        for problem in self._problems.values():
            problem.n_guards = len(watched)
            problem.n_checked = sum(1 for g in watched if g.kind is not None)
        self._watched = watched

    def integrate(self, z, stance, x0, t, t_end, t_limit, watched, tau, record_dt=0.0,
                  law=None, period=0.0, t_update=0.0):
        """One call (see the class); returns (Outcome, t, tau (4,) held at the end,
        t_update, samples (count, row) view)."""
        self._set_guards(watched)
        problem = self._problems[stance]
        law_fn = None if law is None else law[stance]
        if law_fn is not self._law_fn[stance]:  # ctypes fields rewritten only on a change
            problem.law = _CFun(None, None, None) if law_fn is None else _cfun(law_fn)
            self._law_fn[stance] = law_fn
        run = self._run
        self._z[:] = z
        self._tau[:] = tau
        run.t, run.t_end, run.t_limit, run.x0 = t, t_end, t_limit, x0
        run.period, run.t_update = period, t_update
        # A call that continues the last one where it stopped (a new control period)
        # keeps its step size; after an event the next phase chooses afresh.
        run.h_next = self._h_next if (t == self._t_stop and stance == self._stance) else 0.0
        run.record_dt = record_dt
        run.count = 0
        if record_dt > 0:
            span = max(min(t_end, t_limit) - t, 0.0)
            need = math.ceil(span / record_dt) + 8
            if law is not None and period > 0:
                need += math.ceil(span / period)
            if len(self._samples) < need:
                self._samples = np.zeros((max(need, 2 * len(self._samples)), self.row))
            run.samples, run.capacity = self._samples.ctypes.data, len(self._samples)
        else:
            run.samples, run.capacity = None, 0
        code = self.lib.advance(self._problem_refs[stance], self._run_ref)
        z[:] = self._z
        self._t_stop, self._stance = run.t, stance
        self._h_next = run.h_next if code == REACHED else 0.0
        # the signals matter at a guard: a period that reached its end does without them
        signals = None if code == REACHED else Signals(*run.signals)
        outcome = Outcome(code, run.guard, signals, run.t_fail)
        if record_dt > 0 and run.count >= run.capacity:
            raise RuntimeError("compiled simulator: sample buffer too small")
        samples = self._samples[:run.count] if run.count else self._no_samples
        return outcome, run.t, self._tau.copy(), run.t_update, samples

    # Statistics since this integrator was made, accumulated by the C calls.
    @property
    def evaluations(self) -> int:
        """Right-hand-side evaluations."""
        return self._run.evaluations

    @property
    def steps(self) -> int:
        """Accepted steps."""
        return self._run.steps

    @property
    def rejected(self) -> int:
        """Rejected steps."""
        return self._run.rejected
