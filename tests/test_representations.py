"""Property-based tests of the five floating-base representations (docs/study-settings.md, Table I).

Every analytic Jacobian is compared with central finite differences (tests/fd.py)
at relative error max|A - N| / max(1, max|N|) <= 1e-6. The step is EPS = 1e-5: truncation
~1e-10 |f'''|, and pin.exp6's own round-off (up to 6e-13 just above its Taylor switch at
angle 1.2e-4, measured against 40-digit mpmath) stays below 1e-7 once divided by the step
(with 1e-6 it reaches 6e-7). Other steps where stated: near angle pi, where pin.log3 is
noisier (see ``fd_step``), and near the rpy gimbal lock (see
``test_rpy_jacobians_near_gimbal_lock``). Maps are not differenced across the se3 / quat3
log's jump at angle pi.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from fd import assert_jacobian_close, jacobian_fd
from hypothesis import Phase, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lietraj.representations import REPRESENTATIONS, get_representation
from lietraj.representations.lie import SERIES_BELOW, jexp6, jlog6
from lietraj.representations.rpy import body_rate_matrix, euler_rate_matrix

REPS = list(REPRESENTATIONS)  # every registered representation; the groups below name those with a formula of their own
QUATS = [name for name, cls in REPRESENTATIONS.items() if cls.nx == 7]
GROUP_INTEGRATION = ["se3", "quat2", "quat3"]
GROUP_DIFFERENCE = ["se3", "quat3"]
EPS = 1e-5
FAST = settings(max_examples=20, deadline=None)


# ---------------------------------------------------------------- strategies


def vectors(n, lo, hi):
    return arrays(np.float64, n, elements=st.floats(lo, hi, allow_nan=False, allow_subnormal=False))


def unit_vectors(n):
    return vectors(n, -1.0, 1.0).filter(lambda v: np.linalg.norm(v) > 0.1).map(lambda v: v / np.linalg.norm(v))


poses = st.builds(lambda p, q: pin.XYZQUATToSE3(np.concatenate([p, q])), vectors(3, -2.0, 2.0), unit_vectors(4))
twists = vectors(6, -3.0, 3.0)
steps = st.floats(0.01, 0.1)
scales = st.floats(0.5, 2.0)


@st.composite
def states(draw, name):
    """Coordinates of ``name``: se3 angles up to 1.9 pi, quaternions of norm 0.5..2 and
    either sign, rpy with pitch at least 0.2 from the gimbal lock (tested separately)."""
    p = draw(vectors(3, -2.0, 2.0))
    if name == "se3":
        return np.concatenate([p, draw(unit_vectors(3)) * draw(st.floats(0.0, 1.9 * np.pi))])
    if name == "rpy":
        pitch = draw(st.floats(-np.pi / 2 + 0.2, np.pi / 2 - 0.2)) + draw(st.sampled_from([0.0, np.pi]))
        return np.concatenate([p, [draw(st.floats(-2 * np.pi, 2 * np.pi)), pitch, draw(st.floats(-2 * np.pi, 2 * np.pi))]])
    return np.concatenate([p, draw(unit_vectors(4)) * draw(scales) * draw(st.sampled_from([1.0, -1.0]))])


# ---------------------------------------------------------------- helpers


def angle(pose):
    """Rotation angle of a pose, in [0, pi]."""
    return np.linalg.norm(pin.log3(pose.rotation))


def assert_pose_close(a, b, atol=1e-9):
    np.testing.assert_allclose(a.homogeneous, b.homogeneous, atol=atol, rtol=0)


def relative_log(rep, x1, x2):
    return pin.log6(rep.pose(x1).actInv(rep.pose(x2))).vector


# pin.log3 (log.hxx) uses theta / sin(theta) * unskew(R) until cos(theta) < -1 + eps^(1/3), i.e. while
# d = pi - theta > 3.5e-3, with an absolute error ~1e-15 / d^2 there (measured: 8e-11 at d = 3.5e-3,
# 4e-13 at d = 0.05; ~1e-15 once it switches to its near-pi formula). Central differences divide that
# error by eps, so a map taking the log of a rotation with 1e-2 <= d < 0.3 is differenced with
# eps = 1e-4 (noise / eps <= 1e-7, truncation ~1e-8 |f'''|); 3e-3 <= d < 1e-2 (noise / eps up to 1e-6)
# is skipped, and so is d < 1e-4, where the FD steps could cross the se3 chart's jump at angle pi.


def fd_step(*angles):
    """FD step for a map that takes the log of rotations of these angles; None: do not difference there."""
    d = np.pi - max(angles, default=0.0)
    if d < 1e-4 or 3e-3 <= d < 1e-2:
        return None
    return 1e-4 if 1e-2 <= d < 0.3 else EPS


def chart_angle(rep, x):
    """The angle whose log the se3 chart takes in from_pose (the other charts take none)."""
    return angle(rep.pose(x)) if rep.name == "se3" else 0.0


def difference_angle(rep, x1, x2):
    """The angle whose log the se3 / quat3 difference takes (plain differences take none)."""
    return angle(rep.pose(x1).actInv(rep.pose(x2))) if rep.name in GROUP_DIFFERENCE else 0.0


def step_or_skip(*angles):
    eps = fd_step(*angles)
    assume(eps is not None)
    return eps


def check_tangent_map(rep, x, eps=EPS):
    numeric = jacobian_fd(lambda dx: relative_log(rep, x, x + dx), np.zeros(rep.nx), eps)
    assert_jacobian_close(rep.tangent_map(x), numeric)


def check_integrate_jacobians(rep, x, twist, h):
    moved, d_dx, d_dtwist = rep.integrate(x, twist, h)
    eps = step_or_skip(chart_angle(rep, moved))
    assert_jacobian_close(d_dx, jacobian_fd(lambda y: rep.integrate(y, twist, h)[0], x, eps))
    assert_jacobian_close(d_dtwist, jacobian_fd(lambda v: rep.integrate(x, v, h)[0], twist, eps))


def check_difference_jacobians(rep, x1, x2):
    _, d_dx1, d_dx2 = rep.difference(x1, x2)
    eps = step_or_skip(difference_angle(rep, x1, x2))
    assert_jacobian_close(d_dx1, jacobian_fd(lambda y: rep.difference(y, x2)[0], x1, eps))
    assert_jacobian_close(d_dx2, jacobian_fd(lambda y: rep.difference(x1, y)[0], x2, eps))


def check_residual_jacobians(rep, x, twist, x_next, h):
    _, d_dx, d_dtwist, d_dnext = rep.integration_residual(x, twist, x_next, h)
    moved = rep.integrate(x, twist, h)[0]
    eps = step_or_skip(chart_angle(rep, moved), difference_angle(rep, moved, x_next))
    assert_jacobian_close(d_dx, jacobian_fd(lambda y: rep.integration_residual(y, twist, x_next, h)[0], x, eps))
    assert_jacobian_close(d_dtwist, jacobian_fd(lambda v: rep.integration_residual(x, v, x_next, h)[0], twist, eps))
    assert_jacobian_close(d_dnext, jacobian_fd(lambda y: rep.integration_residual(x, twist, y, h)[0], x_next, eps))


def free_flyer_model():
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    return model


# ---------------------------------------------------------------- round trips and config


@pytest.mark.parametrize("name", REPS)
@FAST
@given(data=st.data())
def test_round_trip(name, data):
    """pose(from_pose(M)) == M; from_pose(pose(x)) has x's pose; scaling rho leaves the pose alone."""
    rep = get_representation(name)
    pose = data.draw(poses)
    x = rep.from_pose(pose)
    assert x.shape == (rep.nx,)
    assert_pose_close(rep.pose(x), pose)
    y = data.draw(states(name))
    assert_pose_close(rep.pose(rep.from_pose(rep.pose(y))), rep.pose(y))
    if name in QUATS:
        scaled = np.concatenate([x[:3], x[3:] * data.draw(scales)])
        assert_pose_close(rep.pose(scaled), pose)


@pytest.mark.parametrize("name", REPS)
@FAST
@given(data=st.data())
def test_config_is_valid_free_flyer(name, data):
    """config(x) is a normalised Pinocchio free-flyer configuration of pose(x)."""
    rep = get_representation(name)
    x = data.draw(states(name))
    q = rep.config(x)
    assert q.shape == (7,)
    assert abs(np.linalg.norm(q[3:]) - 1.0) < 1e-12
    assert pin.isNormalized(free_flyer_model(), q, 1e-12)
    assert_pose_close(pin.XYZQUATToSE3(q), rep.pose(x))


# ---------------------------------------------------------------- tangent map


@pytest.mark.parametrize("name", REPS)
@FAST
@given(data=st.data())
def test_tangent_map(name, data):
    """tangent_map(x) == d/d dx log6(pose(x)^-1 pose(x + dx)) at dx = 0."""
    rep = get_representation(name)
    check_tangent_map(rep, data.draw(states(name)))


# ---------------------------------------------------------------- integrate


@pytest.mark.parametrize("name", REPS)
@FAST
@given(data=st.data(), twist=twists, h=steps)
def test_integrate_value(name, data, twist, h):
    """se3/quat2/quat3: pose(integrate) == pose(x) exp6(V h), as pin.integrate; quat1/rpy: the study's first-order formulas."""
    rep = get_representation(name)
    x = data.draw(states(name))
    moved = rep.integrate(x, twist, h)[0]
    assert moved.shape == (rep.nx,)
    pose = rep.pose(x)
    if name in GROUP_INTEGRATION:
        assert_pose_close(rep.pose(moved), pose * pin.exp6(twist * h))
        q_next = pin.integrate(free_flyer_model(), rep.config(x), twist * h)
        assert_pose_close(rep.pose(moved), pin.XYZQUATToSE3(q_next))
        return
    np.testing.assert_allclose(moved[:3], x[:3] + pose.rotation @ twist[:3] * h, atol=1e-12)
    if name == "quat1":  # rho^ + 1/2 rho^ (x) (omega h, 0)
        unit = x[3:] / np.linalg.norm(x[3:])
        product = pin.Quaternion(unit[3], *unit[:3]) * pin.Quaternion(0.0, *(0.5 * twist[3:] * h))
        np.testing.assert_allclose(moved[3:], unit + product.coeffs(), atol=1e-12)
    else:  # theta + W omega h, W the inverse of E (E itself is checked by test_tangent_map)
        rates = np.linalg.inv(rep.tangent_map(x)[3:, 3:])
        np.testing.assert_allclose(moved[3:], x[3:] + rates @ twist[3:] * h, atol=1e-10)
    # First order: the pose error against the exact exp6 step is O(h^2) (a wrong first-order
    # term would leave an error ~ |V| h, far above this bound for h = 1e-4).
    small = 1e-4
    exact = pose * pin.exp6(twist * small)
    error = np.linalg.norm(pin.log6(exact.actInv(rep.pose(rep.integrate(x, twist, small)[0]))).vector)
    assert error <= 100.0 * (np.linalg.norm(twist) * small) ** 2 + 1e-12


@pytest.mark.parametrize("name", REPS)
@FAST
@given(data=st.data(), twist=twists, h=steps)
def test_integrate_jacobians(name, data, twist, h):
    """d integrate / dx and d integrate / dtwist against finite differences."""
    rep = get_representation(name)
    x = data.draw(states(name))
    check_integrate_jacobians(rep, x, twist, h)


# ---------------------------------------------------------------- difference


@pytest.mark.parametrize("name", REPS)
@FAST
@given(data=st.data())
def test_difference_value(name, data):
    """difference(x, x) == 0; se3/quat3: log6(pose(x1)^-1 pose(x2)); quat1/quat2/rpy: plain x2 - x1 (the study's)."""
    rep = get_representation(name)
    x1, x2 = data.draw(states(name)), data.draw(states(name))
    np.testing.assert_allclose(rep.difference(x1, x1)[0], np.zeros(rep.ndiff), atol=1e-12)
    value = rep.difference(x1, x2)[0]
    assert value.shape == (rep.ndiff,)
    if name in GROUP_DIFFERENCE:
        np.testing.assert_allclose(value, relative_log(rep, x1, x2), atol=1e-12)
        assert_pose_close(rep.pose(x1) * pin.exp6(value), rep.pose(x2))
    else:  # quat1, quat2 (raw coordinates, not normalised: see PlainQuaternionDifference), rpy
        np.testing.assert_allclose(value, x2 - x1, atol=1e-12)


@pytest.mark.parametrize("name", REPS)
@FAST
@given(data=st.data())
def test_difference_jacobians(name, data):
    """d difference / dx1 and / dx2 against finite differences."""
    rep = get_representation(name)
    x1, x2 = data.draw(states(name)), data.draw(states(name))
    check_difference_jacobians(rep, x1, x2)


# ---------------------------------------------------------------- integration residual


@pytest.mark.parametrize("name", REPS)
@FAST
@given(data=st.data(), twist=twists, h=steps)
def test_integration_residual(name, data, twist, h):
    """The residual vanishes at x_next = integrate(x, V, h), to round-off: 1e-12, plus for se3 Pinocchio's
    log3 round-off of ~1e-15 / (pi - angle)^2 where the moved pose's rotation angle nears pi
    (tests/cases.py; se3 coordinates reach 1.9 pi, so a moved pose can); its three Jacobians match
    finite differences."""
    rep = get_representation(name)
    x = data.draw(states(name))
    moved = rep.integrate(x, twist, h)[0]
    residual = rep.integration_residual(x, twist, moved, h)[0]
    near_pi = 0.0
    if name == "se3":  # its chart is log6: the moved coordinates carry log3's round-off (at most 1e-9 here)
        near_pi = 1e-15 / max(np.pi - np.linalg.norm(pin.log3(rep.pose(moved).rotation)), 1e-3) ** 2
    np.testing.assert_allclose(residual, np.zeros(rep.ndiff), atol=1e-12 + near_pi)
    x_next = data.draw(states(name))
    check_residual_jacobians(rep, x, twist, x_next, h)
    check_residual_jacobians(rep, x, twist, moved, h)


# ---------------------------------------------------------------- double cover


@pytest.mark.parametrize("name", ["quat2", "quat3"])
@FAST
@given(data=st.data(), lin=vectors(3, -3.0, 3.0), axis=unit_vectors(3), turn=st.floats(0.0, 0.95 * np.pi))
def test_integrate_picks_quaternion_sign(name, data, lin, axis, turn):
    """integrate returns the sign of the moved quaternion with positive dot product to the input's (steps up to 0.95 pi)."""
    rep = get_representation(name)
    x = data.draw(states(name))
    twist = np.concatenate([lin, axis * turn])
    moved = rep.integrate(x, twist, 1.0)[0]
    assert np.dot(moved[3:], x[3:]) > 0.0
    assert abs(np.linalg.norm(moved[3:]) - 1.0) < 1e-12


@pytest.mark.parametrize("name", ["quat2", "quat3"])
@settings(max_examples=10, deadline=None)
@given(data=st.data(), lin=vectors(3, -1.0, 1.0), axis=unit_vectors(3), speed=st.floats(5.0, 20.0))
def test_integrate_chain_is_continuous(name, data, lin, axis, speed):
    """200 steps of a constant twist (several turns): the quaternions form a continuous path that
    leaves the starting hemisphere (no sign reset), and the final pose is pose(x0) exp6(200 V h)."""
    rep = get_representation(name)
    x = x0 = data.draw(states(name))
    twist, h, n = np.concatenate([lin, axis * speed]), 0.05, 200
    step_angle = speed * h
    dots = []
    for _ in range(n):
        moved = rep.integrate(x, twist, h)[0]
        previous = x[3:] / np.linalg.norm(x[3:])
        assert np.linalg.norm(moved[3:] - previous) <= 2.0 * np.sin(step_angle / 4.0) + 1e-9
        dots.append(np.dot(moved[3:], x0[3:]))
        x = moved
    assert min(dots) < 0.0  # total turn >= 50 rad: the path has crossed to -rho0 continuously
    assert_pose_close(rep.pose(x), rep.pose(x0) * pin.exp6(twist * h * n), atol=1e-8)


@pytest.mark.parametrize("name", QUATS)
@FAST
@given(pose=poses)
def test_from_pose_previous_flips_sign(name, pose):
    """from_pose(M, previous) with previous's quaternion = -rho returns -rho (same position)."""
    rep = get_representation(name)
    x = rep.from_pose(pose)
    flipped = rep.from_pose(pose, previous=np.concatenate([x[:3], -x[3:]]))
    np.testing.assert_allclose(flipped, np.concatenate([x[:3], -x[3:]]), atol=0)
    np.testing.assert_allclose(rep.from_pose(pose, previous=x), x, atol=0)


# ---------------------------------------------------------------- singular points

# 1.5e-4 and 5e-4 lie just above eps^(1/4) = 1.2e-4, where pin.Jexp6 / pin.Jlog6 leave their Taylor
# branch. With pin 4.1 se3 and quat3 fail there: both evaluate beta'(t)/t = -2/t^4 + (1 + sin t/t) /
# (2 t^2 (1 - cos t)) directly, a catastrophic cancellation (2.6e5 instead of 1/360 at t = 3e-4) that
# puts errors up to ~5e-5 per metre of translation into their upper-right block (at t = 1.3e-4;
# 7e-7 at 5e-4, 2e-8 at 1e-3).
SINGULAR_ANGLES = {
    name: [0.0, 1e-8, 1e-5, 1.5e-4, 5e-4, np.pi - 1e-3] + ([1.5 * np.pi, 1.9 * np.pi] if name == "se3" else [np.pi])
    for name in REPS
}


@pytest.mark.parametrize("name,rot", [(n, a) for n in REPS for a in SINGULAR_ANGLES[n]])
@settings(max_examples=6, deadline=None, phases=(Phase.explicit, Phase.reuse, Phase.generate))  # no slow shrinking
@given(
    data=st.data(),
    lin=vectors(3, -2.0, 2.0),
    axis=unit_vectors(3),
    twist_kind=st.sampled_from(["zero", "tiny", "random"]),
    direction=twists,
    h=steps,
)
def test_jacobians_at_singular_angles(name, rot, data, lin, axis, twist_kind, direction, h):
    """At rotation angles 0, 1e-8, 1e-5 (Taylor branches), 1.5e-4, 5e-4 (just past them), pi - 1e-3,
    pi (quaternions, rpy) and 1.5 pi, 1.9 pi (se3 beyond pi), with zero, 1e-8 or random twists, every
    Jacobian matches FD; the difference also to a pose 2 m away with identity rotation (relative angle rot)."""
    rep = get_representation(name)
    if name == "se3":
        x = np.concatenate([lin, axis * rot])
    else:
        x = rep.from_pose(pin.SE3(pin.exp3(axis * rot), lin))
        if name in QUATS:
            x[3:] *= data.draw(scales)
        else:  # rpy: the gimbal lock has its own test
            assume(abs(np.cos(x[4])) > 0.1)
    twist = {"zero": np.zeros(6), "tiny": 1e-8 * direction, "random": direction}[twist_kind]
    moved = rep.integrate(x, twist, h)[0]
    check_tangent_map(rep, x)
    check_integrate_jacobians(rep, x, twist, h)
    check_difference_jacobians(rep, x, x)
    check_difference_jacobians(rep, x, moved)
    far = rep.from_pose(pin.SE3(np.eye(3), lin + [2.0, 0.0, 0.0]))
    if fd_step(difference_angle(rep, x, far)) is not None:  # not at relative angle pi
        check_difference_jacobians(rep, x, far)
    check_residual_jacobians(rep, x, twist, x, h)
    check_residual_jacobians(rep, x, twist, moved, h)


@pytest.mark.parametrize("distance", [1e-2, 1e-3, 1e-4])
@pytest.mark.parametrize("sign", [1.0, -1.0])
@settings(max_examples=10, deadline=None)
@given(lin=vectors(3, -2.0, 2.0), roll=st.floats(-np.pi, np.pi), yaw=st.floats(-np.pi, np.pi), twist=twists, h=steps)
def test_rpy_jacobians_near_gimbal_lock(distance, sign, lin, roll, yaw, twist, h):
    """rpy at pitch = +-(pi/2 - d): the Jacobians of integrate and the residual still match FD.

    W(theta) ~ 1/cos(pitch) = 1/d, so the k-th pitch derivative of integrate grows like
    1/d^(k+1) and the central-difference truncation error relative to the Jacobian is
    ~ eps^2 / d^2: the pitch step is taken relative to the distance to the singularity,
    eps = 1e-4 d (truncation ~1e-8; a fixed 1e-6 gives ~1e-4 at d = 1e-4). The other
    coordinates, the twist and x_next keep EPS = 1e-5: the moved angles are large
    (~ |omega h| / d, up to 3e3), and a step of 1e-4 d on them would lose the difference
    to round-off (ulp(3e3) / 2e-8 ~ 2e-5). The tangent map (E(theta)) is bounded: fixed step.
    """
    rep = get_representation("rpy")
    x = np.concatenate([lin, [roll, sign * (np.pi / 2 - distance), yaw]])
    x_eps = np.full(6, EPS)
    x_eps[4] = 1e-4 * distance
    check_tangent_map(rep, x)
    moved, d_dx, d_dtwist = rep.integrate(x, twist, h)
    assert_jacobian_close(d_dx, jacobian_fd(lambda y: rep.integrate(y, twist, h)[0], x, x_eps))
    assert_jacobian_close(d_dtwist, jacobian_fd(lambda v: rep.integrate(x, v, h)[0], twist, EPS))
    x_next = moved + 0.1
    _, r_dx, r_dtwist, r_dnext = rep.integration_residual(x, twist, x_next, h)
    assert_jacobian_close(r_dx, jacobian_fd(lambda y: rep.integration_residual(y, twist, x_next, h)[0], x, x_eps))
    assert_jacobian_close(r_dtwist, jacobian_fd(lambda v: rep.integration_residual(x, v, x_next, h)[0], twist, EPS))
    assert_jacobian_close(r_dnext, jacobian_fd(lambda y: rep.integration_residual(x, twist, y, h)[0], x_next, EPS))


def test_rpy_euler_rate_matrix_blows_up_at_gimbal_lock():
    """Gimbal lock: |W(theta)| >= 1/cos(pitch) grows without bound as pitch -> pi/2, and E = W^-1 becomes singular."""
    distances = 10.0 ** -np.arange(1, 8)
    norms = []
    for d in distances:
        theta = np.array([0.3, np.pi / 2 - d, -0.7])
        rates = euler_rate_matrix(theta)
        norms.append(np.linalg.norm(rates, 2))
        assert norms[-1] * np.cos(theta[1]) >= 1.0 - 1e-9
        assert abs(np.linalg.det(body_rate_matrix(theta))) <= 1.01 * d
        np.testing.assert_allclose(rates @ body_rate_matrix(theta), np.eye(3), atol=1e-12 / d)
    assert np.all(np.diff(norms) > 0) and norms[-1] > 1e6


@settings(max_examples=30, deadline=None)
@given(
    lin=vectors(3, -2.0, 2.0),
    base=vectors(3, -np.pi, np.pi).filter(lambda t: abs(t[1]) < np.pi / 2 - 0.1),
    wraps=arrays(np.int64, 3, elements=st.integers(-2, 2)),
    alternate=st.booleans(),
    noise=vectors(6, -0.1, 0.1),
)
def test_rpy_from_pose_unwraps_to_previous(lin, base, wraps, alternate, noise):
    """rpy.from_pose(M, previous) returns the Euler angles of M nearest previous, among theta + 2 pi k
    and the alternate solution (roll + pi, pi - pitch, yaw + pi) + 2 pi k."""
    rep = get_representation("rpy")
    theta = base + np.array([np.pi, np.pi - 2 * base[1], np.pi]) * alternate + 2 * np.pi * wraps
    x = np.concatenate([lin, theta])
    found = rep.from_pose(rep.pose(x), previous=x + noise)
    np.testing.assert_allclose(found, x, atol=1e-9)


# ---------------------------------------------------------------- registry


def test_get_representation_unknown_name():
    """An unknown name raises ValueError listing every known representation."""
    with pytest.raises(ValueError) as error:
        get_representation("nope")
    assert "nope" in str(error.value)
    for name in REPS:
        assert name in str(error.value)
    assert {"se3", "quat1", "quat2", "quat3", "rpy"} <= set(REPRESENTATIONS)  # the paper's five
    for name in REPS:
        rep = get_representation(name)
        assert rep.name == name and rep.nx in (6, 7) and rep.ndiff in (6, 7)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_se3_jacobians_on_stacks_that_mix_series_and_pinocchio(seed):
    """jexp6 / jlog6 on a stack whose rotation angles fall on both sides of SERIES_BELOW: Jlog6(exp6(xi))
    inverts Jexp6(xi) row by row, and both match Pinocchio wherever Pinocchio is accurate (angles below
    its own Taylor switch at 1.2e-4, and above SERIES_BELOW; in between, its linear-angular block is not)."""
    rng = np.random.default_rng(seed)
    angles = np.concatenate([[0.0], 10.0 ** rng.uniform(-9, -4.5, 5), 10.0 ** rng.uniform(-3, -2.01, 5),
                             rng.uniform(0.011, 3.0, 5)])
    axes = rng.normal(size=(len(angles), 3))
    xi = np.concatenate([rng.normal(scale=2.0, size=(len(angles), 3)), axes / np.linalg.norm(axes, axis=1, keepdims=True) * angles[:, None]], axis=1)
    order = rng.permutation(len(xi))
    xi, angles = xi[order], angles[order]
    poses = [pin.exp6(x) for x in xi]
    logs = np.array([pin.log6(pose).vector for pose in poses])
    exp_jacobians, log_jacobians = jexp6(xi), jlog6(poses, logs)
    np.testing.assert_allclose(log_jacobians, jlog6(poses), atol=1e-15)
    np.testing.assert_allclose(log_jacobians @ jexp6(logs), np.broadcast_to(np.eye(6), log_jacobians.shape), atol=1e-9)
    accurate = (angles < 1.2e-4) | (angles > SERIES_BELOW)
    np.testing.assert_allclose(exp_jacobians[accurate], [pin.Jexp6(x) for x in xi[accurate]], atol=1e-12)
    np.testing.assert_allclose(log_jacobians[accurate], [pin.Jlog6(poses[i]) for i in np.flatnonzero(accurate)], atol=1e-12)
