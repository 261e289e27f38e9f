"""Soundness as a property of the kinds leg_closure, platform_jacobian and lqr_gain (issue 18).

From the reference answer (derived by hand, tests/stage04_answers.py; the LQR gain by SciPy's
Riccati solver on A and B by finite differences, tests/test_stage06_check.py) each test generates
transformations that keep the answer right -- a closure times a factor nonzero everywhere, the
other equivalent closures (both working modes' IK at once, the vector loop turned by R(phi)), a
Jacobian row times a factor nonzero on the workspace and the same factor in A and B, the other
sign convention, the weights Q and R scaled together -- and transformations that change it -- one
working mode's IK as a closure, a factor that vanishes somewhere in the workspace (x, sin(phi),
phi**2, a leg's serial-singularity measure), different factors in A and B, a stabilizing gain
that is no LQR design, R scaled alone. Every sound one must pass, every unsound one must not;
the counts are printed (``pytest -s``) and asserted. The platform checks sample every working
mode (and so every assembly mode) and the poses where x, y or phi vanish (check.platform).
"""
from __future__ import annotations

import control
import numpy as np
import pytest
import sympy as sp

import course_lib as cl
from stage04_answers import (A_PTS, L1, L2, PSI, ROT, TH, closure_forms,  # tests/ on sys.path
                             jacobian_rows, leg_angle, phi, platform_joint, textbook_rows, x, y)

RHO, ALPHA = sp.symbols("rho1:4"), sp.symbols("alpha1:4")


@pytest.fixture(scope="module")
def rrr():
    return cl.models.three_rrr()


@pytest.fixture(scope="module")
def prr():
    return cl.models.three_prr()


def tally(kind, results):
    """Print and return {(sound, verdict): count} of ``results`` [(name, sound, status)]."""
    counts = {}
    for _, sound, status in results:
        key = ("sound" if sound else "unsound", "pass" if status == "pass" else "rejected")
        counts[key] = counts.get(key, 0) + 1
    print(f"\n{kind}: " + ", ".join(f"{s} {v}: {n}" for (s, v), n in sorted(counts.items())))
    wrong = [(n, s, st) for n, s, st in results if (st == "pass") != s]
    assert not wrong, f"{kind}: verdicts against soundness: {wrong}"
    return counts


# --- leg_closure ----------------------------------------------------------------------------------
def slider_closure(i=0):
    """The 3-PRR leg's squared closure |B_i - (A_i + rho_i u_i)|**2 - L2**2, and its mode IK."""
    u = sp.Matrix([sp.cos(ALPHA[i]), sp.sin(ALPHA[i])])
    e = platform_joint(i) - sp.Matrix(A_PTS[i]) - RHO[i] * u
    d = platform_joint(i) - sp.Matrix(A_PTS[i])
    ik = {m: d.dot(u) + m * sp.sqrt(d.dot(u)**2 - d.dot(d) + L2**2) for m in (1, -1)}
    return e.dot(e) - L2**2, ik


def closure_transformations(i, architecture):
    """[(name, answer, sound)] for leg i (0-based) of the architecture."""
    if architecture == "3-RRR":
        forms = closure_forms(i)
        base, joint = forms["squared"], TH[i]
        ik = {m: leg_angle(i, mode=m) for m in (1, -1)}
        both = sp.sin((joint - ik[1]) / 2) * sp.sin((joint - ik[-1]) / 2)
        extra = [("distance", forms["distance"], True), ("vector loop", forms["vector"], True),
                 ("vector loop turned by R(phi)", ROT * forms["vector"], True),
                 ("vector loop, rows combined", sp.Matrix([[1, 2], [0, -1]]) * forms["vector"],
                  True),
                 ("vector loop times x", x * forms["vector"], False),
                 ("serial measure times closure", L1 * sp.sin(PSI[i] - joint) * base, False)]
    else:
        base, ik = slider_closure(i)
        joint = RHO[i]
        both = (joint - ik[1]) * (joint - ik[-1])
        extra = []
    sound = [("squared", base, True), ("times -1", -base, True), ("times 3", 3 * base, True),
             ("times -1/4", -base / 4, True), ("times 2*L2", 2 * L2 * base, True),
             ("times L2**2 + 1", (L2**2 + 1) * base, True),
             ("times 1 + x**2", (1 + x**2) * base, True), ("times exp(phi)", sp.exp(phi) * base, True),
             ("as Eq", sp.Eq(base + L2**2, L2**2), True),
             ("both working modes' IK", both, True),
             ("functions of t", cl.to_dynamic(sp.expand(base), [str(joint), "x", "y", "phi"]), True)]
    unsound = [("IK of mode +1", joint - ik[1], False), ("IK of mode -1", joint - ik[-1], False),
               ("times x", x * base, False), ("times y", y * base, False),
               ("times sin(phi)", sp.sin(phi) * base, False), ("times phi**2", phi**2 * base, False),
               ("times x**2 + y**2", (x**2 + y**2) * base, False),
               ("another leg's closure", closure_forms((i + 1) % 3)["squared"]
                if architecture == "3-RRR" else slider_closure((i + 1) % 3)[0], False),
               ("plus another leg's closure", base + (closure_forms((i + 1) % 3)["squared"]
                if architecture == "3-RRR" else slider_closure((i + 1) % 3)[0]), False),
               ("closure plus 1e-3", base + 1e-3, False)]
    return sound + unsound + extra


@pytest.mark.parametrize("builder, legs", [("three_rrr", (1, 3)), ("three_prr", (2,))])
def test_leg_closure_soundness(builder, legs, request):
    model = request.getfixturevalue("rrr" if builder == "three_rrr" else "prr")
    arch = cl.models.parallel.geometry(model).architecture
    results = []
    for leg in legs:
        for name, answer, sound in closure_transformations(leg - 1, arch):
            r = cl.check.leg_closure(answer, model, leg=leg)
            results.append((f"leg {leg}: {name}", sound, r.status))
            if not sound:
                assert r.status != "pass" and "Please tell" not in r.message, (name, r.message)
    counts = tally(f"leg_closure {arch}", results)
    assert counts[("sound", "pass")] >= 11 * len(legs)
    assert counts[("unsound", "rejected")] >= 10 * len(legs)


# --- platform_jacobian ------------------------------------------------------------------------------
NONZERO = [3, sp.Rational(-1, 4), 2 * L2, L2, -L2**2, 1 / L2, L1 * L2, 1 + x**2, sp.exp(phi),
           2 + sp.cos(TH[0]), 3 + sp.sin(PSI[1])]
VANISHING = [x, y, sp.sin(phi), phi**2, x**2 + y**2]


def scaled(A, B, factors):
    D = sp.diag(*factors)
    return D * A, D * B


def jacobian_transformations():
    """[(name, answer, matrix, sound)] on the 3-RRR."""
    A, B = jacobian_rows()
    As, Bs = jacobian_rows(squared=True)
    T = textbook_rows()
    out = [("psi form A", A, "A", True), ("psi form B", B, "B", True),
           ("squared A", As, "A", True), ("squared pair", (As, Bs), "B", True),
           ("textbook A", T, "A", True), ("textbook pair", (T, L2 * B), "B", True),
           ("other sign, B alone", -B, "B", True), ("pair A x' + B q' = 0", (A, -B), "B", True),
           ("pair, both negated", (-A, -B), "B", True)]
    rng = np.random.default_rng(18)
    for _ in range(12):     # one nonzero factor per row, the same in A and B
        picks = [NONZERO[j] for j in rng.choice(len(NONZERO), 3)]
        SA, SB = scaled(A, B, picks)
        name = f"rows times {picks}"
        out += [(name + " (A)", SA, "A", True), (name + " (pair)", (SA, SB), "B", True),
                (name + " (pair, A judged)", (SA, SB), "A", True)]
    for k, f in enumerate(VANISHING):
        row = k % 3
        picks = [1, 1, 1]
        picks[row] = f
        SA, SB = scaled(A, B, picks)
        out += [(f"row {row} times {f} (A)", SA, "A", False),
                (f"row {row} times {f} (pair)", (SA, SB), "B", False)]
    serial = [L1 * sp.sin(PSI[i] - TH[i]) for i in range(3)]      # zero between the modes
    SA, SB = scaled(A, B, serial)
    out += [("rows times the serial measure (A)", SA, "A", False),
            ("rows times the serial measure (pair)", (SA, SB), "B", False)]
    for (fa, fb) in [(2 * L2, 1), (1, 2 * L2), (3, -3), (1, L2)]:
        for row in range(3):
            pa, pb = [1, 1, 1], [1, 1, 1]
            pa[row], pb[row] = fa, fb
            out.append((f"row {row}: A times {fa}, B times {fb}",
                        (scaled(A, B, pa)[0], scaled(A, B, pb)[1]), "B", False))
    out += [("B for A", B, "A", False), ("A transposed", A.T, "A", False),
            ("B typed L1", B.subs(L1, 0.2), "B", False),
            ("arm unrotated", jacobian_rows(rotated=False)[0], "A", False),
            ("A plus 1e-3", A + 1e-3 * sp.ones(3, 3), "A", False)]
    return out


def test_platform_jacobian_soundness(rrr):
    results = []
    for name, answer, matrix, sound in jacobian_transformations():
        r = cl.check.platform_jacobian(answer, rrr, matrix=matrix)
        results.append((name, sound, r.status))
        assert "Please tell" not in r.message, (name, r.message)
    counts = tally("platform_jacobian 3-RRR", results)
    assert counts[("sound", "pass")] >= 40 and counts[("unsound", "rejected")] >= 25


# --- lqr_gain -----------------------------------------------------------------------------------------
def lqr_cases():
    """[(name, answer, options, sound)] about upright (the gains by SciPy's Riccati solver)."""
    from test_stage06_check import ab, gain       # A, B by finite differences
    A, B = ab()
    Q, R = np.diag([5.0, 10.0, 0.1, 0.1]), np.array([[1.0]])
    weights = [(Q, R), (np.diag([1.0, 50.0, 0.0, 0.0]), np.array([[0.5]])),
               (np.eye(4), np.array([[10.0]])), (np.diag([20.0, 1.0, 1.0, 0.5]), np.array([[0.1]]))]
    cases = []
    for Qw, Rw in weights:
        K = gain(A, B, Qw, Rw)
        cases += [("design", {"K": K, "Q": Qw, "R": Rw}, {}, True),
                  ("tuple", (K, Qw, Rw), {}, True),
                  ("lists", {"K": K.tolist(), "Q": Qw.tolist(), "R": Rw.tolist()}, {}, True),
                  ("control.lqr's K", {"K": control.lqr(A, B, Qw, Rw)[0], "Q": Qw, "R": Rw},
                   {}, True),
                  ("K alone, the question's weights", K, {"Q": Qw.tolist(), "R": Rw.tolist()},
                   True)]
        for c in (0.1, 3.0, 100.0):        # Q and R scaled together: the same gain
            cases.append((f"weights times {c}", {"K": K, "Q": c * Qw, "R": c * Rw}, {}, True))
        for c in (10.0, 0.1):
            cases.append((f"R times {c} alone", {"K": gain(A, B, Qw, c * Rw), "Q": Qw,
                                                 "R": Rw}, {}, False))
        cases += [("sign", {"K": -K, "Q": Qw, "R": Rw}, {}, False),
                  ("5 % off", {"K": 1.05 * K, "Q": Qw, "R": Rw}, {}, False),
                  ("hanging", {"K": gain(*ab(theta2=0.0), Qw, Rw), "Q": Qw, "R": Rw}, {}, False),
                  ("state interleaved", {"K": K[:, [0, 2, 1, 3]], "Q": Qw, "R": Rw}, {}, False),
                  ("K alone, no weights", K, {}, False)]
    for poles in ([-0.05, -3.0, -6.0, -9.0], [-1.0, -2.0, -3.0, -4.0], [-5.0, -6.0, -7.0, -8.0]):
        Kp = np.asarray(control.place(A, B, poles))
        assert max(np.linalg.eigvals(A - B @ Kp).real) < 0          # stabilizing, no LQR
        cases += [(f"placed {poles}, alone", Kp, {}, False),
                  (f"placed {poles}, with weights", {"K": Kp, "Q": Q, "R": R}, {}, False)]
    other = weights[1]
    cases.append(("gain of other weights, handed in with Q", {"K": gain(A, B, *other), "Q": Q,
                                                               "R": R}, {}, False))
    return cases


def test_lqr_gain_soundness():
    from test_stage06_check import UP, model
    results = []
    for name, answer, opts, sound in lqr_cases():
        r = cl.check.lqr_gain(answer, model(), equilibrium=UP, **opts)
        results.append((name, sound, r.status))
        assert "Please tell" not in r.message, (name, r.message)
    counts = tally("lqr_gain Furuta", results)
    assert counts[("sound", "pass")] >= 30 and counts[("unsound", "rejected")] >= 30
