"""The kept factorization and the chord predictor turned with the rim
(``MidpointIntegrator(corotate=True)``, tire_core/dynamics.py).

A Jacobian formed before the rim turned is that of the turned tire in turned
coordinates only; with the calibrated tire's steel belt, whose membrane is hundreds of
times stiffer than the mass term 4 M / dt^2, the unturned one stops contracting after a
substep at road speeds, and the solver refactorized at nearly every substep.  Turning
the solve changes Newton's path only: the converged steps are judged on the same
residual, so the forces must agree to the Newton tolerance."""
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tire_core.dynamics import SMALLEST_TURN, _fit_turn, _node_turns, _turned
from tire_core.interface import build_element

CALIBRATED = str(Path(__file__).resolve().parents[1] / "tire_core" / "data" / "225_45R17.toml")


def test_the_fitted_turn_is_the_rotation_that_carried_the_points():
    """Kabsch's least-squares rotation of points moved rigidly is the rotation itself,
    also through a half turn; a translation, a turn below SMALLEST_TURN and points on a
    line give no turn."""
    rng = np.random.default_rng(4)
    A = rng.normal(size=(40, 3))
    for rv in ([0.3, -1.1, 0.4], [0.0, np.pi, 0.0], [2e-6, 0.0, 0.0]):
        R = Rotation.from_rotvec(rv).as_matrix()
        Q = _fit_turn(A, A @ R.T + [1.0, -2.0, 0.5])
        assert np.abs(Q - R).max() < 1e-12
    assert _fit_turn(A, A + [0.3, 0.0, 0.0]) is None
    R = Rotation.from_rotvec([0.0, 0.1 * SMALLEST_TURN, 0.0]).as_matrix()
    assert _fit_turn(A, A @ R.T) is None
    line = np.outer(np.linspace(0.0, 1.0, 10), [1.0, 2.0, 0.0])
    assert _fit_turn(line, line @ Rotation.from_rotvec([0.0, 0.0, 0.5]).as_matrix().T) is None


def _bases(D):
    """Orthonormal tangent bases (n, 3, 2) of unit directors D."""
    e = np.where(np.abs(D[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(D, e)
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    return np.stack([t1, np.cross(D, t1)], axis=2)


def test_each_node_turns_with_the_rim_and_on_to_its_own_director():
    """_node_turns: a node whose director turned with the rim turns with the rim, and its
    director unknowns map by the 2 x 2 rotation between its bases; a director that
    turned on by itself is carried onto it by the least rotation (whose axis a x b does
    not move); a director more than 90 degrees off keeps the rim's turn alone."""
    rng = np.random.default_rng(5)
    n = 60
    Q = Rotation.from_rotvec([0.05, -0.3, 0.1]).as_matrix()
    Df = rng.normal(size=(n, 3))
    Df /= np.linalg.norm(Df, axis=1)[:, None]
    Tf = _bases(Df)
    # rigid: director and basis turned with the rim, the basis then spun about the
    # director by psi (the bases are transported without drill, so they differ so)
    D1 = Df @ Q.T
    psi = rng.uniform(-1.0, 1.0, n)
    QT = Q @ Tf
    T1 = np.stack([np.cos(psi)[:, None] * QT[:, :, 0] + np.sin(psi)[:, None] * QT[:, :, 1],
                   -np.sin(psi)[:, None] * QT[:, :, 0] + np.cos(psi)[:, None] * QT[:, :, 1]], axis=2)
    Qn, C = _node_turns(Q, Df, D1, Tf, T1)
    assert np.abs(Qn - Q).max() < 1e-12
    # T1 = (Q Tf) R(psi), so C = T1^T Q Tf = R(psi)^T
    rot_t = np.stack([np.stack([np.cos(psi), np.sin(psi)], 1), np.stack([-np.sin(psi), np.cos(psi)], 1)], 1)
    assert np.abs(C - rot_t).max() < 1e-12
    # each director turned on by itself
    D2 = D1 + 0.3 * rng.normal(size=(n, 3))
    D2 /= np.linalg.norm(D2, axis=1)[:, None]
    D2[0] = -D1[0]
    Qn, C = _node_turns(Q, Df, D2, Tf, _bases(D2))
    ok = (D1 * D2).sum(axis=1) > 0
    assert np.abs(np.einsum("nij,nj->ni", Qn, Df)[ok] - D2[ok]).max() < 1e-12
    assert np.abs(Qn.transpose(0, 2, 1) @ Qn - np.eye(3)).max() < 1e-12
    assert np.abs(np.linalg.det(Qn) - 1.0).max() < 1e-12
    k = np.cross(D1[1], D2[1])
    assert np.abs(Qn[1] @ np.linalg.solve(Q, k) - k).max() < 1e-12
    assert np.abs(Qn[~ok] - Q).max() < 1e-12
    # C is orthogonal where the director went where the turned basis points
    assert np.abs(C[ok].transpose(0, 2, 1) @ C[ok] - np.eye(2)).max() < 1e-12


def test_the_turned_solve_maps_translations_and_director_unknowns_node_by_node():
    """_turned applies P^T and P node by node on the free unknowns only, and P^T is the
    inverse of P (P orthogonal)."""
    rng = np.random.default_rng(6)
    n = 7
    free = np.ones((n, 5), bool)
    free[2, :3] = False
    free[4, 3:] = False
    where = np.full((n, 5), -1, np.int64)
    where[free] = np.arange(free.sum())
    Qn = Rotation.from_rotvec(rng.normal(size=(n, 3))).as_matrix()
    a = rng.uniform(0, 6, n)
    C = np.stack([np.stack([np.cos(a), -np.sin(a)], 1), np.stack([np.sin(a), np.cos(a)], 1)], 1)
    x = rng.normal(size=free.sum())
    full = np.zeros((n, 5))
    full[free] = x
    y = _turned(x, where, Qn, C, True)
    want = np.zeros((n, 5))
    want[:, :3] = np.einsum("nij,nj->ni", Qn, full[:, :3])
    want[:, 3:] = np.einsum("nij,nj->ni", C, full[:, 3:])
    assert np.abs(y - want[free]).max() < 1e-14
    assert np.abs(_turned(y, where, Qn, C, False) - x).max() < 1e-14


def _spin(corotate, road, steps, speed_kmh, rtol=None):
    """The calibrated tire (24 x 8) at ``speed_kmh``, in the air or rolling at 3 kN on flat
    ground, for ``steps`` communication steps of 1 ms (3 substeps each), with the FMU's
    settings (Newton tolerance ``rtol`` if given): the rim forces and moments (steps, 6),
    and the Newton iterations and factorizations per step."""
    p = {"mesh.n_around": 24, "mesh.n_across": 8, "tire.definition": CALIBRATED}
    if road:
        p["init.vertical_load"] = 3000.0
    if rtol is not None:
        p["solver.rtol"] = rtol
    el = build_element(p)
    el.integrator.corotate = corotate
    count = {"f": 0}
    factorize = el.integrator._factorize_at

    def counted(*a, **k):
        count["f"] += 1
        return factorize(*a, **k)
    el.integrator._factorize_at = counted
    v = speed_kmh / 3.6
    w = v / (el.tire.outer_radius - 0.005)
    el.initialize(position=(0.0, 0.0, 0.32 if road else 0.5), velocity=(v, 0, 0), omega=(0, w, 0),
                  vertical_load=3000.0 if road else None)
    z, h = el.initial_position[2], 1e-3
    out, its = [], 0
    count["f"] = 0
    for k in range(steps):
        th = w * k * h
        o = el.advance(h, (v * k * h, 0.0, z), (np.cos(th / 2), 0.0, np.sin(th / 2), 0.0), (v, 0, 0), (0, w, 0))
        out.append(np.r_[o["force"], o["moment"]])
        its += o["iterations"]
    return np.array(out), its / steps, count["f"] / steps


def test_a_spinning_steel_belted_tire_keeps_its_factorization_when_it_is_turned():
    """In the air at 60 km/h the rim turns 18 mrad per substep: unturned, the kept
    factorization of the steel-belted tire stops contracting and is formed again at
    most steps; turned, a spin at constant speed needs hardly any (measured on this
    mesh: 1.0 and 0.06 per step, 8.7 and 3.1 iterations)."""
    _, its_off, f_off = _spin(False, False, 16, 60.0)
    _, its_on, f_on = _spin(True, False, 16, 60.0)
    assert f_off >= 0.7, f_off
    assert f_on <= 0.25 * f_off, (f_on, f_off)
    assert its_on < 0.6 * its_off, (its_on, its_off)


def test_rolling_on_the_road_the_turned_solve_needs_fewer_factorizations():
    """Rolling at 3 kN and 40 km/h the contact patch is held flat by the road while the
    rim turns (each node's turn is corrected by its own director's)."""
    _, _, f_off = _spin(False, True, 12, 40.0)
    _, _, f_on = _spin(True, True, 12, 40.0)
    assert f_on < 0.7 * f_off, (f_on, f_off)


@pytest.mark.parametrize("road, steps, speed", [(False, 16, 60.0), (True, 12, 40.0)], ids=["air", "road"])
def test_turning_the_solve_changes_the_path_not_the_solution(road, steps, speed):
    """The same steps judged on the same residual: with the tolerance tightened to 1e-6
    of the force scale (about 10 kN here: some 0.01 N) the rim loads of both runs agree
    to 0.05 N and 0.02 N m, out of rim loads up to 160 N in the air (the start's inertia)
    and 4.9 kN rolling; at the FMU's 1e-3 they differ by up to 4 N, a thousand times
    more, as the tolerance allows."""
    a, _, _ = _spin(False, road, steps, speed, rtol=1e-6)
    b, _, _ = _spin(True, road, steps, speed, rtol=1e-6)
    assert np.abs(a[:, :3] - b[:, :3]).max() < 0.05, np.abs(a - b).max(axis=0)
    assert np.abs(a[:, 3:] - b[:, 3:]).max() < 0.02, np.abs(a - b).max(axis=0)
