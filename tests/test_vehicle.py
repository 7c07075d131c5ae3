"""Shared symbolic physics (models_src/vehicle.py) and the parameter table, without FMUs."""
import math
import sys

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cyclo_cosim import paths

if str(paths.ROOT) not in sys.path:  # models_src is a folder of the repo, not an installed package
    sys.path.insert(0, str(paths.ROOT))
from models_src import parameters, vehicle as V  # noqa: E402

P = parameters.params("aerial")


def num(x):
    return np.array(ca.DM(x), dtype=float).squeeze()


@pytest.mark.parametrize("rpy", [(0.1, -0.2, 2.5), (-1.0, 0.7, -3.0), (0.0, 0.0, 0.0)])
def test_euler_quaternion_rotation_agree_with_scipy(rpy):
    q = num(V.euler_to_quat(*rpy))
    ref = Rotation.from_euler("ZYX", rpy[::-1])
    np.testing.assert_allclose(num(V.quat_to_rot(q)), ref.as_matrix(), atol=1e-15)
    np.testing.assert_allclose([num(a) for a in V.quat_to_euler(q)], rpy, atol=1e-14)
    assert abs(np.linalg.norm(q) - 1) < 1e-15


def test_rotor_forces_are_the_cross_products():
    T, d = np.array([0.15, 0.17, 0.2, 0.16]), 0.3
    lx, ly = P["l_x"], P["l_y"]
    r = np.array([[lx, ly, 0], [lx, -ly, 0], [-lx, ly, 0], [-lx, -ly, 0]])
    e = np.array([[0, 0, 1], [0, 0, 1], [math.sin(d), 0, math.cos(d)],
                  [-math.sin(d), 0, math.cos(d)]])
    F = T[:, None] * e
    f, tau = V.rotor_forces(T, d, P)
    np.testing.assert_allclose(num(f), F.sum(0), atol=1e-16)
    np.testing.assert_allclose(num(tau), np.cross(r, F).sum(0), atol=1e-16)
    assert num(tau)[2] == pytest.approx(-ly * math.sin(d) * (T[2] + T[3]), rel=1e-14)


def test_hover_is_an_equilibrium_of_the_rigid_body():
    x = np.r_[0, 0, 5.0, 0, 0, 0, num(V.euler_to_quat(0, 0, 1.0)), 0, 0, 0]
    xdot = num(V.rigid_body_rhs(x, P["mass"] * P["g"], [0, 0, 0], P))
    np.testing.assert_allclose(xdot, 0, atol=1e-15)


def test_quaternion_kinematics_match_rotation_of_body_rates():
    q = num(V.euler_to_quat(0.3, -0.2, 0.8))
    w = np.array([0.5, -1.0, 2.0])
    x = np.r_[np.zeros(6), q, w]
    qdot = num(V.rigid_body_rhs(x, 0.0, [0, 0, 0], P))[6:10]
    h = 1e-6  # body rates: R(t+h) = R(t) exp(h [w]x)
    R1 = Rotation.from_quat(np.r_[q[1:], q[0]]) * Rotation.from_rotvec(h * w)
    q1 = R1.as_quat()
    q1 = np.r_[q1[3], q1[:3]] * np.sign(q1[3] * q[0])
    np.testing.assert_allclose(qdot, (q1 - q) / h, atol=1e-6)


def test_drag_opposes_motion_and_gyroscopic_term():
    q = num(V.euler_to_quat(0, 0, 0.0))
    x = np.r_[0, 0, 5.0, 3.0, -2.0, 1.0, q, 0, 0, 0]
    acc = num(V.rigid_body_rhs(x, P["mass"] * P["g"], [0, 0, 0], P))[3:6]
    assert np.dot(acc, x[3:6]) < 0 and np.all(np.sign(acc) == -np.sign(x[3:6]))
    x = np.r_[np.zeros(6), q, 0, 0, 10.0]  # spin about z alone: no coupling
    x2 = np.r_[np.zeros(6), q, 1.0, 0, 10.0]  # roll + yaw rate couple into pitch (Euler eq.)
    assert num(V.rigid_body_rhs(x, 0, [0, 0, 0], P))[11] == 0
    wy_dot = num(V.rigid_body_rhs(x2, 0, [0, 0, 0], P))[11]
    assert wy_dot == pytest.approx(-(P["Ixx"] - P["Izz"]) * 1.0 * 10.0 / P["Iyy"], rel=1e-12)


def test_quaternion_norm_correction_pulls_back_to_unit():
    q = 1.01 * num(V.euler_to_quat(0.2, 0.1, 0.3))
    qdot = num(V.rigid_body_rhs(np.r_[np.zeros(6), q, 0, 0, 0], 0, [0, 0, 0], P))[6:10]
    assert np.dot(qdot, q) < 0  # shrinks toward |q| = 1


def test_functions_accept_mx_for_the_nmpc():
    x, u = ca.MX.sym("x", 13), ca.MX.sym("u", 4)
    jac = ca.Function("J", [x, u], [ca.jacobian(V.rigid_body_rhs(x, u[0], u[1:], P), x)])
    hover_at_rest = np.r_[0, 0, 1.0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0]  # v = 0: |v| is smoothed
    assert np.all(np.isfinite(num(jac(hover_at_rest, [0.7, 0, 0, 0]))))


def test_parameter_table_is_complete_and_realistic():
    rows = parameters.table()
    assert rows and all(r["source"] and r["unit"] and r["description"] for r in rows)
    op = parameters.operating_point()
    assert 1.2 <= op["thrust_to_weight"] <= 1.5
    assert 0.65 <= op["hover_thrust_fraction"] <= 0.75  # hover ~70 % of max thrust
    assert 3800 <= op["hover_rpm"] <= 4300  # Runco & Benedict: ~4000 rpm, 17.5 gf per rotor
    assert 0.02 <= P["tau_motor"] <= 0.05 and parameters.params("terrestrial")["chi"] > 1
    for k in ("Ixx", "Iyy", "Izz"):
        assert 5e-5 <= P[k] <= 2e-4


def test_parameter_docs_are_current():
    doc = (paths.ROOT / "docs" / "parameters.md").read_text()
    assert doc == parameters.markdown(), "regenerate: python -m models_src.parameters"


def test_paper_eq1_sign_typo():
    """docs/paper.md: the paper's eq. 1 as printed is not a rotation; with the (1, 3) sign
    corrected it is scipy's Z-Y-X rotation, which is what vehicle.quat_to_rot gives."""
    import math

    import numpy as np
    from scipy.spatial.transform import Rotation

    from models_src import vehicle as V

    def eq1(phi, th, psi, sign):
        C, S = math.cos, math.sin
        return np.array([
            [C(psi) * C(th), C(psi) * S(th) * S(phi) - S(psi) * C(phi),
             C(psi) * S(th) * C(phi) + sign * S(psi) * S(phi)],
            [S(psi) * C(th), S(psi) * S(th) * S(phi) + C(psi) * C(phi),
             S(psi) * S(th) * C(phi) - C(psi) * S(phi)],
            [-S(th), C(th) * S(phi), C(th) * C(phi)]])
    printed = eq1(math.pi / 4, 0.0, math.pi / 4, -1)
    assert abs(printed[0] @ printed[2] + math.sqrt(0.5)) < 1e-12      # not orthogonal
    for rpy in ((0.3, -0.2, 1.1), (-0.7, 0.4, -2.0)):
        fixed = eq1(*rpy, +1)
        ref = Rotation.from_euler("ZYX", rpy[::-1]).as_matrix()
        np.testing.assert_allclose(fixed, ref, atol=1e-12)
        q = np.array(V.euler_to_quat(*rpy)).ravel()
        np.testing.assert_allclose(np.array(V.quat_to_rot(q)), ref, atol=1e-12)
