"""The table of check kinds: what each model-aware check asks for, and how it is judged.

In the manner of :data:`scipy.integrate.solve_ivp`'s method table, every check kind is one
:class:`Kind` entry of :data:`KINDS`: its label, the shape its answer must have, the names it
cannot contain (and why), its options with their defaults, how its reference values are computed
and what it diagnoses with. The public checks (``cl.check.mass_matrix``, ``cl.check.gravity``, ...)
and the grader's :func:`verdict` are generated from the table, so a new kind is one entry plus its
reference function and nothing else changes::

    KINDS["constraint_jacobian"] = Kind(
        "constraint_jacobian", "constraint Jacobian", judge_constraint_jacobian, prefix="J",
        shape="constraints x q", forbidden=("rates", "accelerations", "inputs"), why=...,
        reference=constraint_jacobian_values, diagnoses=("transpose", "entries"), ...)

:func:`verdict` is a pure function of ``(kind, answer, model spec, options)``: it reads no
environment variable and keeps no state but the caches of :mod:`.reference` (keyed by the model's
content). The in-notebook checks are thin wrappers that record the call in
:data:`~course_lib.check.REGISTRY`; inside a grading kernel (``COURSE_LIB_GRADING=1``) they pass
``diagnose=False``, because the grader recomputes every verdict, diagnosis included, in its own
process.
"""
from __future__ import annotations

import difflib
import os
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from ..models import catalogue
from . import control as _control
from .compare import ATOL, RTOL, compare_verdict
from .derived import (constraint_jacobian_at, constraint_jacobian_values,
                      judge_constraint_jacobian, judge_coriolis, judge_output, judge_quantity)
from .dynamics import equations as judge_equations, linearization as judge_linearization
from .normalize import AnswerError, is_unanswered
from .questions import judge_entries
from .reference import model_reference, reference
from .diagnose import vouched
from .registry import VOUCHED_FOR, passed_quantities, record
from .result import LABELS, make_result

__all__ = ["Kind", "KINDS", "verdict", "model_spec", "model_from_spec", "PUBLIC", "COMMON"]

#: Options every model-aware kind takes, with their defaults.
COMMON = {"rtol": RTOL, "atol": ATOL, "confirm": "auto", "timeout": 1.0}
_META = ("question", "points", "hidden")


@dataclass(frozen=True)
class Kind:
    """One kind of check: one entry of :data:`KINDS`.

    Attributes
    ----------
    name, label : str
        The kind's key (``"mass_matrix"``) and how messages name it (``"mass matrix"``).
    judge : callable
        ``judge(kind, answer, ref, options, meta) -> CheckResult``; ``ref`` is the model's
        :class:`~course_lib.check.reference.Reference` (the expected answer for ``compare``).
    prefix : str
        How entries are labelled (``M`` gives ``M[0, 1]``).
    shape : str
        ``"square"`` (n x n), ``"vector"`` (n), ``"scalar"``, ``"constraints x q"`` or
        ``"free"`` (the judge reads the answer itself).
    forbidden, why : tuple of str, str
        Groups of names the answer cannot contain (``"coordinates"``, ``"rates"``,
        ``"accelerations"``, ``"inputs"``) and the reason, told to the student.
    options : dict
        The kind's own options and their defaults (plain JSON data, so the grader can recompute
        the verdict from the registry record).
    reference : callable or None
        ``reference(ref, options, mutation=None) -> values (entries, N)`` at the sample points.
    scale : callable or None
        ``scale(ref, options) -> magnitudes`` of the terms of the reference values.
    values_at : callable or None
        ``values_at(ref, options, env)``: the reference at other points (diagnosis).
    names : callable or None
        ``names(ref) -> set`` of the names the reference depends on.
    expressions : callable or None
        ``expressions(ref) -> list`` of symbolic reference entries, for a bounded symbolic
        confirmation of borderline numbers; None: numbers only.
    diagnoses : tuple of str
        What a wrong answer is explained with: ``"mutations"`` (the mistakes of the model's
        topology), ``"numbers"`` (numbers typed for parameters), ``"asymmetry"``,
        ``"transpose"``, ``"entries"`` (which entries differ, which symbols they involve).
    part : str or None
        The attribute of an EOM object that answers this kind (an EOM given as the answer).
    needs_eom : bool
        Whether the reference needs the model's equations of motion.
    available : callable or None
        ``available(ref) -> bool``: whether the model defines the quantity at all.
    needs_model : bool
        False for ``compare`` (its spec is the expected answer).
    model_only : bool
        True when the judge reads only ``ref.model`` and ``ref.memo`` (the platforms'
        kinematics): it gets a :func:`~.reference.model_reference`, and the model's equations of
        motion are not formed for it.
    doc : str
        The docstring of the public check function.
    """

    name: str
    label: str
    judge: Callable
    prefix: str = ""
    shape: str = "free"
    forbidden: tuple = ()
    why: str = ""
    options: dict = field(default_factory=dict)
    reference: Callable | None = None
    scale: Callable | None = None
    values_at: Callable | None = None
    names: Callable | None = None
    expressions: Callable | None = None
    diagnoses: tuple = ("mutations", "numbers", "entries")
    part: str | None = None
    needs_eom: bool = True
    available: Callable | None = None
    needs_model: bool = True
    model_only: bool = False
    doc: str = ""

    def defaults(self) -> dict:
        """Every option of this kind with its default (common ones included)."""
        return dict(COMMON, **self.options) if self.needs_model else dict(self.options)


def _pieces(name, prog=None):
    """reference / scale / values_at / names for a quantity of the reference's own table."""
    def ref_values(ref, opts, mutation=None):
        return ref.values(name, mutation)

    def scale(ref, opts):
        return ref.magnitudes(name)

    def values_at(ref, opts, env):
        return ref.values_at(name, env)

    def names(ref):
        p = getattr(ref, prog) if prog else ref.progF
        return set(p.names) if p is not None else set()
    return dict(reference=ref_values, scale=scale, values_at=values_at, names=names)


def _expressions(getter):
    return lambda ref: list(getter(ref.eom))


_CONFIGURATION = ("rates", "accelerations", "inputs")


# --- the docstrings of the public checks --------------------------------------------------------
_DOCS = {}
_DOCS["mass_matrix"] = """Check a mass matrix ``M(q)`` (n x n) against ``model.eom.mass_matrix``.

    Parameters
    ----------
    answer : sympy.Matrix, nested list, numpy array, or an EOM
        Rows and columns in the order of the model's coordinates ``q``.
    model : Model
    question, points, hidden :
        Question id (records the call in REGISTRY), points and whether the check is hidden.
    **options
        ``rtol``, ``atol`` (tolerances), ``diagnose`` (default True), ``confirm``/``timeout``
        (symbolic confirmation of borderline numbers, see :func:`course_lib.check.compare`).

    Returns
    -------
    CheckResult

    Examples
    --------
    The classic relative-angle mistake on the double pendulum: link 2's inertia multiplied by
    theta2_dot alone.

    >>> import sympy as sp, course_lib as cl
    >>> model = cl.double_pendulum()
    >>> m1, m2, L1, a1, a2, I1, I2, th2 = sp.symbols("m1 m2 L1 a1 a2 I1 I2 theta2")
    >>> c = sp.cos(th2)
    >>> M11 = I1 + m1*a1**2 + m2*(L1**2 + a2**2 + 2*L1*a2*c)
    >>> M12 = m2*(a2**2 + L1*a2*c)
    >>> result = mass_matrix(sp.Matrix([[M11, M12], [M12, I2 + m2*a2**2]]), model)
    >>> result.status, result.wrong_entries
    ('fail', [(0, 0), (0, 1), (1, 0)])
    >>> print(result.diagnosis)  # doctest: +NORMALIZE_WHITESPACE
    Your mass matrix matches the model in which the rotational inertia I2 of link 2 multiplies
    theta2_dot**2 alone (it appears only in M[1, 1]). The angular velocity of link 2 is
    theta1_dot + theta2_dot (theta2 is measured relative to the link before it), so its
    rotational energy is I2*(theta1_dot + theta2_dot)**2/2 and I2 appears in M[0, 0], M[0, 1]
    and M[1, 1].
    """

_DOCS["forcing"] = """Check a forcing vector (the right-hand side of ``M q'' = forcing``), n entries.

    ``forcing = B r + Q - C(q, q') q' - G(q)``: inputs and friction included, ``M q''`` not.
    Options as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, g, I, th = sp.symbols("m a g I theta")
    >>> forcing([-m*g*a*sp.sin(th)], cl.single_pendulum()).status
    'pass'
    >>> print(forcing([m*g*a*sp.sin(th)], cl.single_pendulum()).diagnosis)
    ... # doctest: +ELLIPSIS
    Your forcing vector matches the model in which gravity acts the wrong way ...
    """

_DOCS["kinetic_energy"] = """Check a kinetic energy ``T(q, q')`` (a single expression). Options as for
    :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, I, thd = sp.symbols("m a I theta_dot")
    >>> kinetic_energy(m*a**2*thd**2/2, cl.single_pendulum()).diagnosis
    ... # doctest: +ELLIPSIS
    'Your kinetic energy matches the model in which the link has no rotational inertia ...'
    """

_DOCS["potential_energy"] = """Check a potential energy ``V(q)`` (a single expression).

    A potential energy that differs from the model's by a constant (another zero level of height)
    is the same physics and passes, with a note, unless ``constant=False``. Other options as for
    :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, g, th = sp.symbols("m a g theta")
    >>> r = potential_energy(m*g*a*(1 - sp.cos(th)), cl.single_pendulum())
    >>> print(r)  # doctest: +NORMALIZE_WHITESPACE
    ✓ potential energy: correct, up to a constant: it differs from the model's by a*g*m, i.e.
    another zero level of height, which changes nothing in the equations of motion.
    """

_DOCS["equations"] = """Check the full set of equations of motion.

    Accepted: a list/Matrix of expressions (each ``= 0``), equations ``Eq(lhs, rhs)`` (also one
    matrix equation), an EOM, a pair ``(M, forcing)``, or the accelerations solved as a dict
    ``{theta1_ddot: ...}``. Any row order, sign, scaling or combination that is still the same set
    of equations passes: the check compares the accelerations the equations imply, and says which
    convention was used. A combination ``P`` of the model's rows (``your rows = P (M q'' -
    forcing)``) is the same set only when it holds no rates, inputs or time and is invertible on
    the whole domain: a factor ``theta_dot`` (``d(T + V)/dt = 0``), ``cos(theta)`` or
    ``theta - 1`` fails, with where it says nothing about the accelerations (checked at rest, on
    sweeps of each coordinate through every multiple of 90 deg, and by the sign of det P).
    ``form="explicit"`` asks for the equations solved for the accelerations
    (``q_i'' - f_i = 0``, any order and sign). Other options as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, g, I, th, thdd = sp.symbols("m a g I theta theta_ddot")
    >>> r = equations([sp.Eq(-m*g*a*sp.sin(th), (I + m*a**2)*thdd)], cl.single_pendulum())
    >>> print(r)  # doctest: +NORMALIZE_WHITESPACE
    ✓ equations of motion: correct: everything on the other side of the equals sign
    (forcing - M q'' = 0, as in tau - ... = M q''), the same set of equations.
    """

_DOCS["linearization"] = """Check a linearization ``x' = A x + B r`` about an equilibrium, state ``x = [q, q']``.

    Parameters
    ----------
    answer : (A, B), {"A": A, "B": B}, an object with ``.A``, ``.B``, or A alone (no inputs)
        A is 2n x 2n, B is 2n x (number of inputs); symbolic in the parameters, or numbers
        (then compared at the model's default parameter values, relative tolerance
        ``numeric_rtol``).
    model : Model
    **options
        ``equilibrium``: coordinates of the equilibrium, a dict by name or a sequence (default
        all zero); ``inputs0``: the inputs there (default zero); ``numeric_rtol`` (1e-6);
        the others as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, g, I = sp.symbols("m a g I")
    >>> k = m*g*a/(I + m*a**2)
    >>> linearization(sp.Matrix([[0, 1], [-k, 0]]), cl.single_pendulum()).status
    'pass'
    >>> r = linearization(sp.Matrix([[0, 1], [k, 0]]), cl.single_pendulum())
    >>> print(r.diagnosis)  # doctest: +NORMALIZE_WHITESPACE
    Your linearization matches the model in which the linearization is about theta = pi instead
    of theta = 0. Linearize about the equilibrium the question asks for: the gravity terms change
    sign between the hanging and the upright position. (From the linearization alone this cannot
    be told apart from the model in which gravity acts the wrong way (the gravity terms have the
    opposite sign).)
    """

_DOCS["gravity"] = """Check a gravity vector ``G(q)`` (n entries), the configuration forces on the left of
    ``M q'' + C q' + G = B r + Q``.

    Options as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, g, th = sp.symbols("m a g theta")
    >>> gravity([m*g*a*sp.sin(th)], cl.single_pendulum()).status
    'pass'
    >>> print(gravity([-m*g*a*sp.sin(th)], cl.single_pendulum()).diagnosis)
    ... # doctest: +ELLIPSIS
    Your gravity vector matches the model in which gravity acts the wrong way ...
    """

_DOCS["coriolis"] = """Check a Coriolis/centrifugal matrix ``C(q, q')`` (n x n).

    C is not unique: any matrix whose product ``C q'`` equals the model's velocity terms is
    right, and the message says whether it is the Christoffel choice
    ``C_ij = sum_k c_ijk q'_k`` with ``c_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2`` (the
    one for which ``M' - 2 C`` is skew-symmetric). Options as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m2, L1, a2, th2, t1d, t2d = sp.symbols("m2 L1 a2 theta2 theta1_dot theta2_dot")
    >>> h = m2*L1*a2*sp.sin(th2)
    >>> C = sp.Matrix([[-h*t2d, -h*(t1d + t2d)], [h*t1d, 0]])
    >>> print(coriolis(C, cl.double_pendulum()))  # doctest: +NORMALIZE_WHITESPACE
    ✓ Coriolis matrix: correct: C q' is the model's, and your C is the Christoffel choice
    (M' - 2 C is skew-symmetric).
    >>> print(coriolis(-C, cl.double_pendulum()).diagnosis)  # doctest: +ELLIPSIS
    Your C q' matches the model in which the Coriolis and centrifugal terms have the wrong sign...
    """

_DOCS["constraint_jacobian"] = """Check the Jacobian ``d phi / dq`` of a model's holonomic constraints ``phi(q) = 0``.

    One row per constraint, one column per coordinate (all of them, independent and dependent,
    in the order of ``model.q``). The same constraints written otherwise -- rows in another
    order, a row times a constant (phi written the other way round) -- pass, with a note. A
    transposed answer is diagnosed. Options as for :func:`mass_matrix`.

    Examples
    --------
    A link of length L whose tip drives a slider along the horizontal x axis (a slider-crank
    without its rod), built the plain SymPy way: coordinates theta (independent) and x
    (dependent), one constraint x = L sin(theta):

    >>> import sympy as sp, sympy.physics.mechanics as me
    >>> from course_lib.models.base import Model, Parameter, newtonian_system
    >>> th, x, w, v = me.dynamicsymbols("theta x omega v")
    >>> L = sp.Symbol("L")
    >>> system, _ = newtonian_system()
    >>> system.add_coordinates(th)
    >>> system.add_coordinates(x, independent=False)
    >>> system.add_speeds(w)
    >>> system.add_speeds(v, independent=False)
    >>> system.add_kdes(th.diff() - w, x.diff() - v)
    >>> system.add_holonomic_constraints(L*sp.sin(th) - x)
    >>> model = Model("slider", system, (Parameter(L, "length", "m", 1.0),))
    >>> J = sp.Matrix([[L*sp.cos(sp.Symbol("theta")), -1]])
    >>> constraint_jacobian(J, model).status
    'pass'
    >>> print(constraint_jacobian(J.T, model).diagnosis)  # doctest: +NORMALIZE_WHITESPACE
    Rows and columns are swapped: the constraint Jacobian has one row per constraint
    (d phi_i/dq) and one column per coordinate (theta, x), in that order.
    """

_DOCS["output"] = """Check an expression for a named model output (``model.outputs[name]``), e.g. the pivot
    force ``R_x`` of a pendulum.

    The answer may keep the accelerations ``q''`` or eliminate them through the equations of
    motion: it is evaluated on the model's motion (the accelerations the EOM give at each
    sample state). Options: ``name`` (required), the others as for :func:`mass_matrix`.

    Examples
    --------
    >>> import sympy as sp, course_lib as cl
    >>> m, a, g, I, th, thd, thdd = sp.symbols("m a g I theta theta_dot theta_ddot")
    >>> R_y = m*a*(sp.sin(th)*thdd + sp.cos(th)*thd**2) + m*g
    >>> output(R_y, cl.single_pendulum(), name="R_y").status
    'pass'
    >>> eliminated = R_y.subs(thdd, -m*g*a*sp.sin(th)/(I + m*a**2))
    >>> output(eliminated, cl.single_pendulum(), name="R_y").status
    'pass'
    >>> print(output(R_y - 2*m*g, cl.single_pendulum(), name="R_y").diagnosis)
    ... # doctest: +ELLIPSIS
    Your R_y matches the model in which gravity acts the wrong way ...
    """

_DOCS["quantity"] = """Check a number from an analysis (a period, a peak force) against the model's value.

    ``name`` picks the reference from :data:`course_lib.check.analysis.QUANTITIES` (``"period"``
    small-oscillation or, with ``amplitude=``, at that amplitude; ``"peak_force"`` over a swing
    from rest at ``amplitude``); ``parameters`` (a dict of values) replaces the model's
    defaults; ``rtol`` is the relative tolerance (default 1e-3). A question asks for the
    significant figures ``N = ceil(log10(5 / rtol))`` (4 for 1e-3, 5 for 1e-4, 3 for 1 %: every
    value correctly rounded to N figures passes) and says so in its text; a value that differs
    from the model's only by rounding to fewer figures fails with "rounded too coarsely: give N
    significant figures".

    Examples
    --------
    >>> import numpy as np, course_lib as cl
    >>> model = cl.single_pendulum()
    >>> p = model.defaults()
    >>> J = p["I"] + p["m"] * p["a"]**2
    >>> T0 = 2 * np.pi * np.sqrt(J / (p["m"] * p["g"] * p["a"]))
    >>> quantity(T0, model, name="period").status
    'pass'
    >>> r = quantity(T0, model, name="period", amplitude=2.0)
    >>> r.status, r.diagnosis  # doctest: +ELLIPSIS
    ('fail', 'Your value is the small-oscillation period ...')
    """



# --- the table --------------------------------------------------------------------------------
def _defined(prog):
    return lambda ref: getattr(ref, prog) is not None


#: Every check kind, by name (see :class:`Kind`).
KINDS = {
    "mass_matrix": Kind(
        "mass_matrix", "mass matrix", judge_entries, prefix="M", shape="square",
        forbidden=_CONFIGURATION,
        why="the mass matrix depends only on the coordinates and the parameters",
        **_pieces("mass_matrix", "progM"), expressions=_expressions(lambda e: e.mass_matrix),
        diagnoses=("mutations", "numbers", "asymmetry", "entries"), part="mass_matrix",
        doc=_DOCS["mass_matrix"]),
    "forcing": Kind(
        "forcing", "forcing vector", judge_entries, prefix="forcing", shape="vector",
        forbidden=("accelerations",),
        why="the forcing holds no accelerations: M q'' stays on the left of M q'' = forcing",
        **_pieces("forcing", "progF"), expressions=_expressions(lambda e: e.forcing),
        part="forcing", doc=_DOCS["forcing"]),
    "kinetic_energy": Kind(
        "kinetic_energy", "kinetic energy", judge_entries, prefix="T", shape="scalar",
        forbidden=("accelerations", "inputs"),
        why="the kinetic energy depends on the coordinates and their rates only",
        **_pieces("kinetic_energy", "progT"),
        expressions=_expressions(lambda e: [e.kinetic_energy]), part="kinetic_energy",
        available=_defined("progT"), doc=_DOCS["kinetic_energy"]),
    "potential_energy": Kind(
        "potential_energy", "potential energy", judge_entries, prefix="V", shape="scalar",
        forbidden=_CONFIGURATION, why="the potential energy depends on the configuration only",
        options={"constant": True}, **_pieces("potential_energy", "progV"),
        expressions=_expressions(lambda e: [e.potential_energy]), part="potential_energy",
        available=_defined("progV"), doc=_DOCS["potential_energy"]),
    "gravity": Kind(
        "gravity", "gravity vector", judge_entries, prefix="G", shape="vector",
        forbidden=_CONFIGURATION,
        why="G(q) holds the configuration forces: no rates, accelerations or inputs",
        **_pieces("gravity", "progF"), expressions=_expressions(lambda e: e.gravity),
        part="gravity", doc=_DOCS["gravity"]),
    "coriolis": Kind(
        "coriolis", "Coriolis matrix", judge_coriolis, prefix="C", shape="square",
        forbidden=("accelerations", "inputs"),
        why="C(q, q') depends on the coordinates and their rates only",
        **_pieces("coriolis", "progF"), part="coriolis", doc=_DOCS["coriolis"]),
    "constraint_jacobian": Kind(
        "constraint_jacobian", "constraint Jacobian", judge_constraint_jacobian, prefix="J",
        shape="constraints x q", forbidden=_CONFIGURATION,
        why="the constraint Jacobian d phi/dq depends only on the coordinates and the parameters",
        reference=constraint_jacobian_values,
        scale=lambda ref, opts: np.abs(constraint_jacobian_values(ref, opts)),
        values_at=constraint_jacobian_at, names=lambda ref: set(ref.constraints().names),
        diagnoses=("transpose", "numbers", "entries"), needs_eom=False,
        doc=_DOCS["constraint_jacobian"]),
    "output": Kind(
        "output", "output", judge_output, prefix="", shape="scalar", options={"name": None},
        doc=_DOCS["output"]),
    "quantity": Kind(
        "quantity", "value", judge_quantity, options={"name": None, "amplitude": None,
                                                      "parameters": None, "rtol": 1e-3},
        doc=_DOCS["quantity"]),
    "equations": Kind(
        "equations", "equations of motion", judge_equations, prefix="equation",
        options={"form": None}, doc=_DOCS["equations"]),
    "linearization": Kind(
        "linearization", "linearization", judge_linearization, prefix="A",
        options={"equilibrium": None, "inputs0": None, "numeric_rtol": 1e-6},
        doc=_DOCS["linearization"]),
    "compare": Kind(
        "compare", "answer", lambda kind, answer, expected, opts, meta: compare_verdict(
            expected, answer, **opts, **{k: meta[k] for k in _META}), needs_model=False,
        options={"rtol": RTOL, "atol": ATOL, "symbols": [], "domain": {}, "confirm": "auto",
                 "timeout": 1.0}),
}
# closed loop (stage 03)
from .closed_loop import (DOCS as _LOOP_DOCS, ON_THE_LOOP, jacobian_judge,  # noqa: E402
                          loop_judge, loop_kinds, output_judge)
for _name in ON_THE_LOOP:
    KINDS[_name] = replace(KINDS[_name], judge=loop_judge(KINDS[_name].judge,
                                                          form=ON_THE_LOOP[_name]))
KINDS["constraint_jacobian"] = replace(KINDS["constraint_jacobian"],
                                       judge=jacobian_judge(judge_constraint_jacobian))
KINDS["output"] = replace(KINDS["output"], judge=output_judge(judge_output))
KINDS.update(loop_kinds(Kind, _LOOP_DOCS))
# end closed loop (stage 03)
# spatial (stage 05)
from .poles import DOC as _POLES_DOC, judge_poles  # noqa: E402
KINDS["poles"] = Kind(
    "poles", "poles", judge_poles, prefix="pole",
    options={"equilibrium": None, "inputs0": None, "parameters": None, "rtol": 1e-4},
    doc=_POLES_DOC)
# end spatial (stage 05)
# parallel platforms (stage 04)
from . import platform as _platform  # noqa: E402 - the stage's judges, registered in this block
from . import platform_dynamics as _platform_dyn  # noqa: E402
KINDS.update({
    "leg_inverse_kinematics": Kind(
        "leg_inverse_kinematics", "inverse kinematics", _platform.judge_leg_ik,
        options=_platform.OPTIONS["leg_inverse_kinematics"], model_only=True,
        doc=_platform.DOCS["leg_inverse_kinematics"]),
    "platform_jacobian": Kind(
        "platform_jacobian", "Jacobian", _platform.judge_jacobian, prefix="J",
        options=_platform.OPTIONS["platform_jacobian"], model_only=True,
        doc=_platform.DOCS["platform_jacobian"]),
    "platform_mass_matrix": Kind(
        "platform_mass_matrix", "reduced mass matrix", _platform_dyn.judge_mass_matrix,
        prefix="M", options=_platform.OPTIONS["platform_mass_matrix"],
        doc=_platform_dyn.DOCS["platform_mass_matrix"]),
    "leg_closure": Kind(
        "leg_closure", "loop closure", _platform.judge_leg_closure,
        options=_platform.OPTIONS["leg_closure"], model_only=True,
        doc=_platform.DOCS["leg_closure"]),
    "singular_angle": Kind(
        "singular_angle", "singular angle", _platform_dyn.judge_singular_angle,
        options=_platform.OPTIONS["singular_angle"], model_only=True,
        doc=_platform_dyn.DOCS["singular_angle"]),
    "assembly_mode": Kind(
        "assembly_mode", "assembly mode", _platform_dyn.judge_assembly_mode,
        options=_platform_dyn.POSE_OPTIONS["assembly_mode"], model_only=True,
        doc=_platform_dyn.POSE_DOCS["assembly_mode"]),
    "serial_singularity": Kind(
        "serial_singularity", "serial singularity", _platform_dyn.judge_serial_singularity,
        options=_platform_dyn.POSE_OPTIONS["serial_singularity"], model_only=True,
        doc=_platform_dyn.POSE_DOCS["serial_singularity"]),
})
# end parallel platforms (stage 04)
KINDS["lqr_gain"] = _control.entry(Kind)  # the LQR gain (stage 06): course_lib/check/control.py
KINDS["input_gain"] = _control.input_gain_entry(Kind)  # beta of y'' = alpha + beta r (stage 06)
for _kind in KINDS.values():
    LABELS.setdefault(_kind.name, _kind.label)


# --- model specs (what the grader stores) --------------------------------------------------------
def model_spec(model) -> dict:
    """``{"builder": name, "options": {...}}``: how to rebuild ``model`` in another process."""
    builder = getattr(model, "builder", None)
    return {"builder": None if builder is None else builder.__name__,
            "options": dict(getattr(model, "options", {}) or {})}


_SPEC_CACHE: dict = {}


def model_from_spec(spec):
    """The model a spec describes (a Model is returned as is).

    Only the public names of the registry (:func:`course_lib.models.catalogue.builder`) can be
    named, so a record cannot make the grader call anything else.

    Examples
    --------
    >>> model_from_spec({"builder": "double_pendulum", "options": {"angles": "absolute"}}).name
    'double pendulum (absolute angles)'
    """
    if all(hasattr(type(spec), a) for a in ("eom", "q")) and hasattr(spec, "parameters"):
        return spec  # a Model (its equations are not formed here: some kinds need none)
    name = spec.get("builder") if isinstance(spec, dict) else None
    func = catalogue.builder(name)
    options = dict(spec.get("options") or {})
    key = (name, tuple(sorted((k, repr(v)) for k, v in options.items())))
    if key not in _SPEC_CACHE:
        _SPEC_CACHE[key] = func(**options)
    return _SPEC_CACHE[key]


# --- the verdict ----------------------------------------------------------------------------------
def _options(kind, options):
    opts = kind.defaults()
    unknown = set(options) - set(opts)
    if unknown:
        name = sorted(unknown)[0]
        close = difflib.get_close_matches(name, list(opts) + list(_META) + ["diagnose"], n=1)
        raise AnswerError("invalid", f"unknown option {name!r} for this check"
                                     + (f"; did you mean {close[0]!r}?" if close else "."))
    opts.update(options)
    return opts


def _same_quantity(kind, a, b):
    """Whether models ``a`` and ``b`` have the same quantity ``kind`` (by name, expanded)."""
    key = (kind, id(a), id(b))
    if key not in _SAME:
        import sympy

        from .compare import plain_by_name

        def of(model):
            eom = model.eom
            return {"kinetic_energy": lambda: [model.kinetic_energy],
                    "potential_energy": lambda: [model.potential_energy],
                    "mass_matrix": lambda: list(eom.mass_matrix),
                    "gravity": lambda: list(eom.gravity),
                    "forcing": lambda: list(eom.forcing)}[kind]()
        try:
            xs, ys = of(a), of(b)
            _SAME[key] = len(xs) == len(ys) and all(
                sympy.expand(sympy.expand_trig(plain_by_name(x) - plain_by_name(y))) == 0
                for x, y in zip(xs, ys, strict=True))
        except Exception:  # noqa: BLE001 - cannot tell: vouches for nothing
            _SAME[key] = False
    return _SAME[key]


_SAME: dict = {}


def vouched_kinds(passed, model):
    """The kinds among ``passed`` (:func:`~course_lib.check.registry.passed_quantities`) whose
    quantity is this model's own (the same model, or one with the same quantity)."""
    out = []
    mine = model_spec(model)
    for item in passed or ():
        kind = item.get("kind")
        try:
            other = item.get("model")
            # a model built in the notebook (no builder) is nobody's record but its own
            same = other.get("builder") is not None and (
                other == mine or _same_quantity(kind, model_from_spec(other), model))
        except Exception:  # noqa: BLE001 - a record the grader cannot rebuild
            same = False
        if same and kind not in out:
            out.append(kind)
    return out


def verdict(kind, answer, spec, *, diagnose=True, passed=None, **options):
    """The verdict of a check, as a pure function of its inputs.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS` (``"compare"``: ``spec`` is the expected answer or its srepr).
    answer : object
        The student's answer (SymPy objects, numbers, containers).
    spec : dict or Model
        ``{"builder": ..., "options": ...}`` as stored in a REGISTRY record, or the model.
    diagnose : bool
        Explain a wrong answer (the grading kernels pass False: the grader diagnoses).
    passed : list of dict, optional
        ``[{"kind", "model"}]``: the quantities whose checks passed earlier in this notebook
        (:func:`~course_lib.check.registry.passed_quantities`); the diagnosis blames none of them.
    **options
        ``question``, ``points``, ``hidden`` and the kind's own options (:attr:`Kind.options`).

    Examples
    --------
    >>> import sympy as sp
    >>> m, a, I = sp.symbols("m a I")
    >>> spec = {"builder": "single_pendulum", "options": {}}
    >>> verdict("mass_matrix", sp.Matrix([[I + m * a**2]]), spec).status
    'pass'
    >>> verdict("mass_matrix", sp.Matrix([[m * a**2]]), spec, diagnose=False).diagnosis is None
    True
    """
    meta = {"question": options.pop("question", None), "points": options.pop("points", 1),
            "hidden": bool(options.pop("hidden", False)), "kind": kind}
    try:
        entry = KINDS.get(kind) if isinstance(kind, str) else None
        if entry is None:
            raise AnswerError("invalid", f"unknown check {kind!r}; use one of "
                                         f"{', '.join(KINDS)}.")
        opts = _options(entry, options)
        if not entry.needs_model:
            return entry.judge(entry, answer, spec, opts, meta)
        opts["diagnose"] = bool(diagnose)
        if is_unanswered(answer):
            raise AnswerError("unanswered", "not answered yet: replace `...` by your answer.")
        try:
            model = model_from_spec(spec)
        except Exception as err:  # noqa: BLE001
            raise AnswerError("invalid", f"the model of this question cannot be built ({err}); "
                                         "this is a problem in the question itself.") from None
        # a quantity checked again vouches no more for itself (the answer may have changed)
        kinds = [k for k in vouched_kinds(passed, model) if k != kind] \
            if diagnose and kind in VOUCHED_FOR else ()
        with vouched(kinds):
            ref = model_reference(model) if entry.model_only else reference(model)
            return entry.judge(entry, answer, ref, opts, meta)
    except AnswerError as err:
        return make_result(err.status, err.message, meta)
    except Exception as err:  # noqa: BLE001 - a check never raises into a notebook
        # a fault of the check, not of the answer: the grader sends it to review
        # (``check_error``), with the traceback
        return make_result("invalid", f"the check could not process this answer "
                                      f"({type(err).__name__}: {err}). Please tell your "
                                      "instructor.", meta,
                           details={"error": repr(err), "check_error": _traceback()})


def _traceback() -> str:
    import traceback
    return traceback.format_exc()[-4000:]


# --- the public checks, generated from the table -------------------------------------------------
def _check(kind, answer, model, question, points, hidden, options):
    options = dict(options)
    diagnose = options.pop("diagnose", True)
    if os.environ.get("COURSE_LIB_GRADING") == "1":
        # inside a grading kernel: the grader recomputes every verdict and its diagnosis in
        # its own process, so the in-kernel check skips the costly diagnosis
        diagnose = False
    result = verdict(kind, answer, model, question=question, points=points, hidden=hidden,
                     diagnose=diagnose, passed=passed_quantities(exclude=question) if diagnose
                     else None, **options)
    if question is not None:
        try:
            spec = {"model": model_spec(model)}
        except Exception:  # noqa: BLE001
            spec = {"model": None}
        record(result, kind=kind, spec=spec, options=options)
    return result


def _public(kind):
    def check(answer, model, *, question=None, points=1, hidden=False, **options):
        return _check(kind.name, answer, model, question, points, hidden, options)
    check.__name__ = check.__qualname__ = kind.name
    check.__doc__ = kind.doc
    return check


#: The public check functions, by name (``cl.check.mass_matrix``, ...).
PUBLIC = {name: _public(kind) for name, kind in KINDS.items() if kind.needs_model}
globals().update(PUBLIC)
