from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tire_core.director import nodal_bases, update_directors


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def random_state(model, rng, pos_amp=0.05, rot_amp=0.3, rigid=True):
    """A large rigid rotation and translation (unless ``rigid`` is False) plus random
    nodal perturbations.

    Returns positions X (nn, 3), unit directors D (nn, 3) and nodal bases T.
    """
    R = Rotation.from_rotvec(rng.normal(size=3) * 1.5).as_matrix() if rigid else np.eye(3)
    size = np.ptp(model.X0, axis=0).max()
    X = model.X0 @ R.T + (rng.normal(size=3) if rigid else 0.0) + pos_amp * size * rng.normal(size=model.X0.shape)
    W = Rotation.from_rotvec(rot_amp * rng.normal(size=model.X0.shape)).as_matrix()
    D = np.einsum("nij,nj->ni", W, model.D0 @ R.T)
    return X, D, nodal_bases(D)


def fd_static_tangent(solver, X, D, T, lam, h=1e-6):
    """Central differences of the reduced static residual over the free unknowns, with
    the director unknowns applied by the rotation update.  Returns (K, K_fd)."""
    from tire_core.static import State
    K = solver.dofs.matrix(solver.residual(State(X, D, T), lam)[2]).toarray()
    free = solver.dofs.free_flat

    def r_of(u):
        full = np.zeros(solver.model.n_nodes * 5)
        full[free] = u
        full = full.reshape(-1, 5)
        D2, T2 = update_directors(D, T, full[:, 3:])
        return solver.residual(State(X + full[:, :3], D2, T2), lam, want_tangent=False)[0].ravel()[free]

    n = solver.dofs.n_free
    Kfd = np.empty((n, n))
    for j in range(n):
        du = np.zeros(n)
        du[j] = h
        Kfd[:, j] = (r_of(du) - r_of(-du)) / (2 * h)
    return K, Kfd


# -- the ShellTire FMU, built once per test session ------------------------------------------
@pytest.fixture(scope="session")
def fmu_file(tmp_path_factory):
    """dist-like ShellTire.fmu built from this tree (tests/test_fmi_native.py overrides
    these fixtures with its own small test FMU)."""
    pytest.importorskip("pythonfmu")
    from fmu.build import build
    return build(tmp_path_factory.mktemp("fmu") / "ShellTire.fmu", quiet=True)


@pytest.fixture(scope="session")
def md(fmu_file):
    from fmpy import read_model_description
    return read_model_description(str(fmu_file))


@pytest.fixture(scope="session")
def vr(md):
    return {v.name: v.valueReference for v in md.modelVariables}


@pytest.fixture(scope="session")
def unzipdir(fmu_file, tmp_path_factory):
    from fmpy import extract
    return Path(extract(str(fmu_file), str(tmp_path_factory.mktemp("unzipped"))))


@pytest.fixture(scope="session")
def c_host(tmp_path_factory):
    """tests/c_host/host.c compiled with gcc."""
    import subprocess
    root = Path(__file__).resolve().parents[1]
    exe = tmp_path_factory.mktemp("host") / "host"
    subprocess.run(["gcc", "-O1", "-Wall", "-Werror", f"-I{root / 'fmu' / 'native'}", "-o", str(exe),
                    str(root / "tests" / "c_host" / "host.c"), "-ldl"], check=True, capture_output=True)
    return exe
