"""Kinematics of the OmniMoBot's three active casters (thesis 2.1, 2.2), as kernels.

The blocks in `kinematics.py` call these functions every tick, interpreted or compiled
(`blockflow.compiler.jit`): the same code runs on lists and tuples of Python floats (small
numpy arrays cost about 1 µs per operation in Python) and on float64 arrays compiled. The
per-caster values are sequences of three pairs: `axes` (a tuple of pairs in Python, a (3, 2)
array compiled), wheel directions, body points and point velocities (tuples of pairs, which
numba keeps as plain values); `phi_lr` (3) and `qd` (6) are lists or arrays. Lengths are
`sqrt(x² + y²)`, not `math.hypot`: Python's hypot is its own (more exact) algorithm, numba's
the C library's, and the two differ in the last bit (the values here are far from the
overflow that hypot avoids).

Conventions (thesis Fig. 3, digest "Wheel kinematics"):

- `axes[i] = (lx, ly)`: steering axis i in {L}; `phi_lr[i]`: steering angle of wheel frame
  {R}_i against {L}; `e_i = (cos phi_lr[i], sin phi_lr[i])` is the wheel's x axis.
- The ground contact point of caster i lies at `l_i + d * e_i` (that is what makes (2-2)
  `omega_steer = -^R v_y / d` the right sign). Rolling (2-1): `omega_wheel = ^R v_x / R`.
- Steering form `thesis` is (2-2); `exact` is the no-slip condition at the contact point for a
  steering angle measured against the body: `omega_steer = -^R v_y / d - w`.
- Joint rates `qd = (omega_wheel_1..3, omega_steer_1..3)`; twist = `(vx, vy, w)`.

Direct kinematics. With either steering form, the in-{L} velocity rebuilt from one caster's two
joint rates by (2-1, 2-2, 2-5), `u_i = R(phi_lr_i) (R omega_wheel, -d omega_steer)`, is the
velocity of a point fixed to the robot: the steering axis `q_i = l_i` for the thesis form, and
the contact point `q_i = l_i + d e_i` for the exact form (the `-w` term is exactly the
rotation of the offset `d e_i`). So every direct method below works on a rigid body's point
velocities `u_i = v + w J q_i` (J: rotation by +90°) and needs no iteration for the exact form.
"""

from __future__ import annotations

import math

from ...compiler.jit import kernel
from .frames import rotate, rotate_back, rotation

CASTERS = (0, 1, 2)

LINKS = ((0, 1), (0, 2), (1, 2))
"""The three mechanical links l_12, l_13, l_23 of 2.2.1 (0-based wheel indices)."""

OPPOSITE = (2, 1, 0)
"""OPPOSITE[k]: the wheel that is not an end of link k (l_12 -> wheel 3, l_13 -> 2, l_23 -> 1)."""

WHEEL_LINKS = ((0, 1), (0, 2), (1, 2))
"""WHEEL_LINKS[i]: the two links (indices into LINKS) that end at wheel i."""

OTHERS = ((1, 2), (0, 2), (0, 1))
"""OTHERS[i]: the two wheels other than wheel i, in order (the ends of the link opposite i)."""

NO_SLIP = (0.0, 0.0, 0.0)
ALL_SLIP = (1.0, 1.0, 1.0)


# ---- frames (2-4, 2-15) --------------------------------------------------------------------

@kernel
def local_to_global(vx: float, vy: float, w: float, phi_gl: float) -> tuple[float, float, float]:
    """(2-15): twist in {L} -> twist in {G}; the rotation rate is the same in both."""
    x, y = rotate(vx, vy, rotation(phi_gl))
    return x, y, w


@kernel
def global_to_local(vx: float, vy: float, w: float, phi_gl: float) -> tuple[float, float, float]:
    """(2-4): twist in {G} -> twist in {L}."""
    x, y = rotate_back(vx, vy, rotation(phi_gl))
    return x, y, w


# ---- inverse Jacobi (2-16 ... 2-21) ----------------------------------------------------------

@kernel
def inverse_jacobi(vx: float, vy: float, w: float, phi_lr, axes, wheel_radius: float,
                   eccentricity: float, exact: bool, qd) -> None:
    """Joint rates from the twist in {L} into `qd`: (2-17 ... 2-20) with phi_GL = 0.

    For a twist in {G} rotate it into {L} with (2-4) first; that is (2-21) with
    `phi_LR + phi_GL` in its first two columns. `qd`: wheel rates 1..3, steering rates 1..3.
    """
    for i in CASTERS:
        lx, ly = axes[i]
        rx, ry = rotate_back(vx - w * ly, vy + w * lx,   # (2-17): ^L v_GR = v + w x l
                             rotation(phi_lr[i]))        # (2-18, 2-19): ^R v_GR = ^R R_L ^L v_GR
        qd[i] = rx / wheel_radius                    # (2-1)
        steer = -ry / eccentricity                   # (2-2)
        qd[3 + i] = steer - w if exact else steer    # exact no-slip form


def inverse_jacobi_matrix(phi_lr: float, phi_gl: float, lx: float, ly: float,
                          wheel_radius: float, eccentricity: float, exact: bool = False):
    """(2-21): the 3x3 inverse Jacobi of one caster, rows (omega_wheel, omega_steer, w).

    `exact` subtracts 1 from the steering row's rotation column. For Cartesian control
    (2-40) or a check by hand; the block uses `inverse_jacobi`.
    """
    a, p = phi_lr + phi_gl, phi_lr
    r, d = wheel_radius, eccentricity
    return [[math.cos(a) / r, math.sin(a) / r, (-ly * math.cos(p) + lx * math.sin(p)) / r],
            [math.sin(a) / d, -math.cos(a) / d,
             (-ly * math.sin(p) - lx * math.cos(p)) / d - (1.0 if exact else 0.0)],
            [0.0, 0.0, 1.0]]


# ---- direct kinematics: per-wheel velocities -------------------------------------------------

@kernel
def wheel_directions(phi_lr):
    """The wheels' x axes e_i = (cos phi_LR_i, sin phi_LR_i) in {L}: R(phi_LR_i) of (2-5)."""
    return rotation(phi_lr[0]), rotation(phi_lr[1]), rotation(phi_lr[2])


@kernel
def wheel_velocities(qd, directions, wheel_radius: float, eccentricity: float):
    """Steps 1-2 of 2.2.1: joint rates -> ^L v_GR_i by (2-1, 2-2) and the rotation (2-5),
    `directions` from `wheel_directions`. Returns ((ux, uy),) * 3 in {L}, the velocities of
    the points `body_points` (module docstring)."""
    # ^R v = (R omega_wheel, -d omega_steer), turned into {L}
    return (rotate(wheel_radius * qd[0], -eccentricity * qd[3], directions[0]),
            rotate(wheel_radius * qd[1], -eccentricity * qd[4], directions[1]),
            rotate(wheel_radius * qd[2], -eccentricity * qd[5], directions[2]))


@kernel
def contact_points(directions, axes, eccentricity: float):
    """The robot-fixed points whose velocities `wheel_velocities` returns for the exact
    steering form: the contact points l_i + d e_i (module docstring; for the thesis form they
    are the steering axes l_i themselves)."""
    (l0x, l0y), (l1x, l1y), (l2x, l2y) = axes
    (c0, s0), (c1, s1), (c2, s2) = directions
    return ((l0x + eccentricity * c0, l0y + eccentricity * s0),
            (l1x + eccentricity * c1, l1y + eccentricity * s1),
            (l2x + eccentricity * c2, l2y + eccentricity * s2))


@kernel
def fastest(u) -> float:
    """The largest of the three speeds |u_i| (the first of equal ones, as `max`)."""
    speed = math.sqrt(u[0][0] * u[0][0] + u[0][1] * u[0][1])
    for i in (1, 2):
        h = math.sqrt(u[i][0] * u[i][0] + u[i][1] * u[i][1])
        if h > speed:
            speed = h
    return speed


@kernel
def centroid(points) -> tuple[float, float]:
    """The mean of three points (or velocities)."""
    (x0, y0), (x1, y1), (x2, y2) = points
    return (x0 + x1 + x2) / 3.0, (y0 + y1 + y2) / 3.0


@kernel
def pole_rotation(uj, uk, qj, qk) -> float:
    """(2-11): the rotation rate from the velocities of two body points, pole at j:
    w = (l_jk x (u_k - u_j))_z / |l_jk|^2."""
    lx, ly = qk[0] - qj[0], qk[1] - qj[1]
    return (lx * (uk[1] - uj[1]) - ly * (uk[0] - uj[0])) / (lx * lx + ly * ly)


# ---- rigid-body fits shared by the methods --------------------------------------------------

@kernel
def pair_twist(uj, uk, qj, qk) -> tuple[float, float, float]:
    """Twist from two wheels j, k: pole at wheel j (2-11), link projections averaged (2-6).

    w = (l_jk x (u_k - u_j))_z / |l_jk|^2; the pole's velocity is u_j with its component along
    l_jk replaced by the mean of both wheels' (2-6); v = pole velocity - w J q_j. This is also
    the least-squares fit of a rigid twist to the two wheels.
    """
    w = pole_rotation(uj, uk, qj, qk)                            # (2-11)
    lx, ly = qk[0] - qj[0], qk[1] - qj[1]
    dux, duy = uk[0] - uj[0], uk[1] - uj[1]
    half = 0.5 * (lx * dux + ly * duy) / (lx * lx + ly * ly)     # (2-6): half the disagreement
    px, py = uj[0] + half * lx, uj[1] + half * ly
    return px + w * qj[1], py - w * qj[0], w


@kernel
def fit_twist(u, q) -> tuple[float, float, float]:
    """Least-squares rigid twist (equal weights, velocity units) to three point velocities.

    With centroid q_m and mean velocity u_m: w = sum (q_i - q_m) x (u_i - u_m) / sum |q_i - q_m|^2,
    v = u_m - w J q_m. For the OmniMoBot's steering axes (q_m = 0, equal radii) this is exactly
    the Simulink form (`mean_twist`).
    """
    qmx, qmy = centroid(q)
    umx, umy = centroid(u)
    num = den = 0.0
    for i in CASTERS:
        (qx, qy), (ux, uy) = q[i], u[i]
        rx, ry = qx - qmx, qy - qmy
        num += rx * (uy - umy) - ry * (ux - umx)
        den += rx * rx + ry * ry
    w = num / den
    return umx + w * qmy, umy - w * qmx, w


@kernel
def slipped_from_links(bad12: bool, bad13: bool, bad23: bool) -> tuple[float, float, float]:
    """Which wheels slipped, from which links failed the coupling check (2.2.1, step 3).

    Both links of the slipping wheel fail and the third holds. One failed link alone means a
    slip perpendicular to one of the other links: either end of the failed link may have
    slipped, so both are flagged. Three failed links: more than one wheel slipped.
    """
    if bad12 + bad13 + bad23 == 1:
        return (1.0 if bad12 or bad13 else 0.0, 1.0 if bad12 or bad23 else 0.0,
                1.0 if bad13 or bad23 else 0.0)
    return (1.0 if bad12 and bad13 else 0.0, 1.0 if bad12 and bad23 else 0.0,
            1.0 if bad13 and bad23 else 0.0)


@kernel
def twist_without(slip, u, q) -> tuple[float, float, float]:
    """Twist from the wheels not flagged in `slip` (at least one flagged).

    One flagged: the pair of the other two (2-11, pole at a non-slipping wheel). Two flagged
    (not identifiable which): the mean of the two pair estimates that each keep the trusted
    wheel as pole. Three: the least-squares fit of all three, the best that is left.
    """
    flagged = (slip[0] != 0.0) + (slip[1] != 0.0) + (slip[2] != 0.0)
    if flagged == 1:
        m = 0 if slip[0] != 0.0 else (1 if slip[1] != 0.0 else 2)    # the flagged wheel
        j, k = OTHERS[m]
        return pair_twist(u[j], u[k], q[j], q[k])
    if flagged == 2:
        k = 0 if slip[0] == 0.0 else (1 if slip[1] == 0.0 else 2)    # the trusted wheel
        f0, f1 = OTHERS[k]                                           # the flagged two
        a = pair_twist(u[k], u[f0], q[k], q[f0])
        b = pair_twist(u[k], u[f1], q[k], q[f1])
        return 0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])
    return fit_twist(u, q)


# ---- the three direct methods --------------------------------------------------------------

@kernel
def link_projection(u, q, a: int, b: int):
    """(2-6) on the link from body point a to b: its unit vector (nx, ny) and the two
    wheels' velocities projected on it, pa and pb (scalar: v_l = (n . v_i) n)."""
    lx, ly = q[b][0] - q[a][0], q[b][1] - q[a][1]
    length = math.sqrt(lx * lx + ly * ly)
    nx, ny = lx / length, ly / length
    return nx, ny, nx * u[a][0] + ny * u[a][1], nx * u[b][0] + ny * u[b][1]


@kernel
def thesis_twist(u, q, tolerance: float):
    """The direct Jacobi algorithm of 2.2.1, steps 3-4: returns (vx, vy, w), slip flags.

    (2-6) projects both wheel velocities on each link l_AB; if they differ by more than
    `tolerance` [m/s] the link fails the coupling check, else they are averaged. Without slip
    each wheel's velocity is rebuilt from its two averaged link projections (2-7 ... 2-10): the
    point whose projections on both links are those values. The thesis writes that point as
    `v1 + lambda1 a` with `a` perpendicular to the projected vector v1, which divides by zero
    when a projection is zero (states 2-7); we write the same point with the link normals,
    which never vanish, so no state needs a special formula. Rotation from the pole at wheel 1
    (2-11); v = mean of the rebuilt wheel velocities (2-14), minus `w J q_mean` when the points
    are not centred on P (q_mean = 0 for the thesis form on the OmniMoBot). With slip: the twist
    from the wheels that did not slip, the pole at one of them (`twist_without`).
    """
    n12x, n12y, pa, pb = link_projection(u, q, 0, 1)
    bad12, s12 = abs(pa - pb) > tolerance, 0.5 * (pa + pb)
    n13x, n13y, pa, pb = link_projection(u, q, 0, 2)
    bad13, s13 = abs(pa - pb) > tolerance, 0.5 * (pa + pb)
    n23x, n23y, pa, pb = link_projection(u, q, 1, 2)
    bad23, s23 = abs(pa - pb) > tolerance, 0.5 * (pa + pb)
    slip = slipped_from_links(bad12, bad13, bad23)
    if slip != NO_SLIP:
        return twist_without(slip, u, q), slip
    # (2-7 ... 2-10): n1 . v = s1, n2 . v = s2 for the two links at each wheel (WHEEL_LINKS)
    rebuilt = (rebuilt_velocity(n12x, n12y, s12, n13x, n13y, s13),
               rebuilt_velocity(n12x, n12y, s12, n23x, n23y, s23),
               rebuilt_velocity(n13x, n13y, s13, n23x, n23y, s23))
    w = pole_rotation(rebuilt[0], rebuilt[1], q[0], q[1])        # (2-11), pole at wheel 1
    qmx, qmy = centroid(q)
    umx, umy = centroid(rebuilt)
    return (umx + w * qmy, umy - w * qmx, w), slip                # (2-14)


@kernel
def rebuilt_velocity(n1x, n1y, s1, n2x, n2y, s2) -> tuple[float, float]:
    """(2-7 ... 2-10): the velocity v with n1 . v = s1 and n2 . v = s2 (two links' unit
    vectors n and mean projections s)."""
    det = n1x * n2y - n1y * n2x             # sine of the angle between the links
    return (s1 * n2y - s2 * n1y) / det, (n1x * s2 - n2x * s1) / det


@kernel
def lstsq_twist(u, q, threshold: float):
    """Least squares over the six rows of (2-21), with rejection of a slipping wheel.

    The rows are scaled to velocities (R times the rolling row, d times the steering row), so
    the fit is `fit_twist` and a wheel's residual is a slip speed in m/s. If a wheel's residual
    exceeds `threshold`, the wheel whose removal leaves the smallest residual is rejected (its
    deletion residual is half the disagreement of the other two on their link) and the twist
    is fitted to the other two. (The largest plain residual is not a usable criterion: a slip
    perpendicular to a wheel's axis radius spreads equally over all three residuals.) If every
    removal still leaves more than `threshold`, more than one wheel slipped: all are flagged
    and the fit of all three is kept.
    """
    vx, vy, w = fit_twist(u, q)
    worst = 0.0
    for i in CASTERS:
        (qx, qy), (ux, uy) = q[i], u[i]
        rx, ry = ux - vx + w * qy, uy - vy - w * qx
        residual = rx * rx + ry * ry
        if residual > worst:                     # max(worst, residual)
            worst = residual
    if worst <= threshold * threshold:
        return (vx, vy, w), NO_SLIP
    best, best_residual = 2, math.inf            # 2: the last link when none is below inf
    for k, (a, b) in enumerate(LINKS):
        lx, ly = q[b][0] - q[a][0], q[b][1] - q[a][1]
        residual = 0.5 * abs(lx * (u[b][0] - u[a][0]) + ly * (u[b][1] - u[a][1])) \
            / math.sqrt(lx * lx + ly * ly)
        if residual < best_residual:
            best, best_residual = k, residual
    if best_residual > threshold:
        return (vx, vy, w), ALL_SLIP
    i = OPPOSITE[best]
    j, k = LINKS[best]
    slip = (1.0 if i == 0 else 0.0, 1.0 if i == 1 else 0.0, 1.0 if i == 2 else 0.0)
    return pair_twist(u[j], u[k], q[j], q[k]), slip


@kernel
def mean_twist(u, axes):
    """The simplified Simulink S-function (Appendix A III): no coupling check, no slip.

    v = mean of the three wheel velocities, w = mean over i of (l_i x v_i)_z / |l_i|^2. Exact
    for steering-axis velocities (thesis steering form) when the axes are centred on P at
    equal radii, as on the OmniMoBot; then it equals the least-squares fit.
    """
    vx, vy = centroid(u)
    w = 0.0
    for i in CASTERS:
        (lx, ly), (ux, uy) = axes[i], u[i]
        w += (lx * uy - ly * ux) / (lx * lx + ly * ly)
    return vx, vy, w / 3.0


# ---- the eight motion states of 2.2.1 -------------------------------------------------------

def motion_links(axes):
    """What `motion_state` needs of the steering axes, computed once: per link (ax, ay, lx,
    ly, |l|) with (ax, ay) its first axis and l the link, and the largest axis radius."""
    links = []
    for a, b in LINKS:
        (ax_, ay_), (bx, by) = axes[a], axes[b]
        lx, ly = bx - ax_, by - ay_
        links.append((ax_, ay_, lx, ly, math.hypot(lx, ly)))
    return tuple(links), max(math.hypot(x, y) for x, y in axes)


@kernel
def motion_state(vx: float, vy: float, w: float, links, radius: float,
                 zero_tolerance: float) -> int:
    """The motion state 1..8 of 2.2.1 for a twist, judged at the steering axes (`links`,
    `radius`: `motion_links(axes)`).

    A link's projection (2-6) is zero when the instantaneous pole lies on its line. 1:
    standstill (all three zero). 5, 6, 7: rotation about steering axis 1, 2, 3 (the two links
    at that axis zero). 2, 3, 4: translation (w = 0) orthogonal to the link opposite wheel 1,
    2, 3, i.e. l_23, l_13, l_12 (that link's projection zero). 8: everything else, including a
    rotation about a point on a link's line that is not an axis. `zero_tolerance` in m/s; the
    rotation counts as zero when |w| times the largest axis radius is below it.
    """
    zero = [False, False, False]
    for k in CASTERS:
        ax_, ay_, lx, ly, length = links[k]
        # velocity of axis a projected on the link (the same at b for a rigid twist)
        proj = (lx * (vx - w * ay_) + ly * (vy + w * ax_)) / length
        zero[k] = abs(proj) <= zero_tolerance
    count = zero[0] + zero[1] + zero[2]
    if count == 3:
        return 1
    if count == 2:
        for i in CASTERS:
            k1, k2 = WHEEL_LINKS[i]
            if zero[k1] and zero[k2]:
                return 5 + i
    if count == 1:
        if abs(w) * radius <= zero_tolerance:
            return 2 + OPPOSITE[zero.index(True)]
    return 8


# ---- odometry -------------------------------------------------------------------------------

@kernel
def pose_increment(x: float, y: float, phi: float, vx: float, vy: float, w: float,
                   dt: float) -> tuple[float, float, float]:
    """New pose in {G} after a constant twist in {L} held for dt (exact arc, (2-15) integrated).

    The displacement in {L} is `[[A, -B], [B, A]] (vx, vy) dt` with A = sin(w dt)/(w dt),
    B = (1 - cos(w dt))/(w dt); it is rotated into {G} by the heading at the interval's start.
    """
    theta = w * dt
    if abs(theta) < 1e-4:                        # series, error below 1e-17
        t2 = theta * theta
        a, b = 1.0 - t2 / 6.0, theta * (0.5 - t2 / 24.0)
    else:
        cos_theta, sin_theta = rotation(theta)
        a, b = sin_theta / theta, (1.0 - cos_theta) / theta
    dxl, dyl = (a * vx - b * vy) * dt, (b * vx + a * vy) * dt
    c, s = rotation(phi)
    return x + c * dxl - s * dyl, y + s * dxl + c * dyl, phi + theta
