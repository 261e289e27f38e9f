"""Stage-04 answers derived by hand, as a student would (for test_stage04_checks and
test_stage04_as_seen): one leg's closure and inverse kinematics, A and B, each mistake made in
the derivation itself."""
import sympy as sp

x, y, phi = sp.symbols("x y phi")
L1, L2 = sp.symbols("L1 L2")
TH = sp.symbols("theta1:4")
PSI = sp.symbols("psi1:4")
A_PTS = [sp.symbols(f"xA{i} yA{i}") for i in (1, 2, 3)]
B_PTS = [sp.symbols(f"xb{i} yb{i}") for i in (1, 2, 3)]
ROT = sp.Matrix([[sp.cos(phi), -sp.sin(phi)], [sp.sin(phi), sp.cos(phi)]])



def platform_joint(i, *, rotated=True):
    b = sp.Matrix(B_PTS[i])
    return sp.Matrix([x, y]) + (ROT * b if rotated else b)


def leg_angle(i=0, *, mode=1, rotated=True, lengths=(L1, L2), direction=sp.atan2):
    """theta_i by hand: the direction of A_i -> B_i plus or minus the angle of the triangle."""
    d = platform_joint(i, rotated=rotated) - sp.Matrix(A_PTS[i])
    dist2 = d.dot(d)
    l1, l2 = lengths
    beta = sp.acos((l1**2 + dist2 - l2**2) / (2 * l1 * sp.sqrt(dist2)))
    heading = direction(d[1], d[0]) if direction is sp.atan2 else sp.atan(d[1] / d[0])
    return heading + mode * beta


def leg_angle_acos_form(i=0):
    """The same angle from the elbow's position: C = A + L1 (cos, sin), |B - C| = L2 solved as
    a cos(theta) + b sin(theta) = c, i.e. theta = atan2(b, a) + acos(c / sqrt(a^2 + b^2))."""
    d = platform_joint(i) - sp.Matrix(A_PTS[i])
    a, b = 2 * L1 * d[0], 2 * L1 * d[1]
    c = d.dot(d) + L1**2 - L2**2
    return sp.atan2(b, a) + sp.acos(c / sp.sqrt(a**2 + b**2))


def jacobian_rows(*, squared=False, rotated=True):
    """A and B by hand: n_i the distal link's direction (cos psi_i, sin psi_i), or the
    derivatives of the squared closure |B_i - C_i|^2 - L2^2."""
    A, B = sp.zeros(3, 3), sp.zeros(3, 3)
    for i in range(3):
        b = sp.Matrix(B_PTS[i])
        arm = ROT * b if rotated else b
        C = sp.Matrix(A_PTS[i]) + L1 * sp.Matrix([sp.cos(TH[i]), sp.sin(TH[i])])
        if squared:
            e = platform_joint(i) - C
            f = e.dot(e) - L2**2
            A[i, :] = sp.Matrix([[f.diff(x), f.diff(y), f.diff(phi)]])
            B[i, i] = -f.diff(TH[i])
        else:
            n = sp.Matrix([sp.cos(PSI[i]), sp.sin(PSI[i])])
            A[i, :] = sp.Matrix([[n[0], n[1], arm[0] * n[1] - arm[1] * n[0]]])
            B[i, i] = L1 * sp.sin(PSI[i] - TH[i])
    return A, B


def textbook_rows():
    """A_i = [(B_i - C_i)^T, (R b_i) x (B_i - C_i)]: the direction not divided by its length."""
    A = sp.zeros(3, 3)
    for i in range(3):
        C = sp.Matrix(A_PTS[i]) + L1 * sp.Matrix([sp.cos(TH[i]), sp.sin(TH[i])])
        e = platform_joint(i) - C
        arm = ROT * sp.Matrix(B_PTS[i])
        A[i, :] = sp.Matrix([[e[0], e[1], arm[0] * e[1] - arm[1] * e[0]]])
    return A


def closure_forms(i=0, *, rotated=True):
    Bp = platform_joint(i, rotated=rotated)
    e = Bp - sp.Matrix(A_PTS[i]) - L1 * sp.Matrix([sp.cos(TH[i]), sp.sin(TH[i])])
    return {"squared": e.dot(e) - L2**2, "distance": sp.sqrt(e.dot(e)) - L2,
            "vector": e - L2 * sp.Matrix([sp.cos(PSI[i]), sp.sin(PSI[i])])}


ALPHA = sp.symbols("alpha1:4")
RHO = sp.symbols("rho1:4")


def slider_travel(i=0, *, mode=1, rotated=True):
    """rho_i of the 3-PRR by hand: |B_i - (A_i + rho u_i)| = L2 is a quadratic in rho; mode +1
    takes the root farther along the guide u_i = (cos alpha_i, sin alpha_i)."""
    u = sp.Matrix([sp.cos(ALPHA[i]), sp.sin(ALPHA[i])])
    d = platform_joint(i, rotated=rotated) - sp.Matrix(A_PTS[i])
    return d.dot(u) + mode * sp.sqrt(d.dot(u)**2 - d.dot(d) + L2**2)


def slider_B():
    """B of the 3-PRR: -df_i/drho_i of f_i = |B_i - C_i| - L2, i.e. n_i . u_i (n_i the link's
    direction at angle psi_i)."""
    return sp.diag(*[sp.cos(PSI[i] - ALPHA[i]) for i in range(3)])
