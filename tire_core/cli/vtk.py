"""VTK output of a shell state for ParaView, through meshio (the ``io`` extra)."""
import numpy as np


def write_vtk(path, model, X, D, point_data=None, cell_data=None):
    """Write the mid-surface at positions X with directors D as a VTU/VTK file.

    Point data always holds the displacement [m] and the director; cell data the
    thickness [m] and the section index.  Extra arrays may be given as dicts of arrays
    with one row per node (point_data) or per element (cell_data).
    """
    try:
        import meshio
    except ImportError as exc:     # an optional extra
        raise ImportError("VTK output needs meshio: pip install 'shelltire[io]'") from exc
    pd = {"displacement": np.asarray(X) - model.X0, "director": np.asarray(D)}
    pd.update(point_data or {})
    cd = {"thickness": [model.thickness], "section": [model.section_index.astype(float)]}
    for k, v in (cell_data or {}).items():
        cd[k] = [np.asarray(v)]
    mesh = meshio.Mesh(np.asarray(X), [("quad", model.conn)], point_data=pd, cell_data=cd)
    mesh.write(path)
    return path


def frame_fields(setup, state):
    """Cell fields of one frame of a rolling or cleat run (a
    :class:`~tire_core.tire_on_rim.TireOnRim` set-up and its state): per element the
    mean contact pressure of its contact points [Pa], the mean magnitude of the brush
    law's tread deflection [m] (0 without it), and the membrane strains E11, E22, 2 E12
    of its mid-surface (the mean over the Gauss points, convected components)."""
    from ..element import element_strains
    from ..shape import N_GP, N_STRAIN
    model, contact = setup.model, setup.contact
    ne = model.n_elements
    pressure = np.zeros(ne)
    brush = np.zeros(ne)
    cp = contact.patch(state.X, state.D)
    npt = contact.cpN.shape[0]
    pressure[contact.elements] = cp[:, 2].reshape(contact.elements.size, npt).mean(axis=1)
    if state.H is not None and state.H.size == contact.elements.size * npt * 3:
        brush[contact.elements] = np.linalg.norm(state.H.reshape(contact.elements.size, npt, 3), axis=2).mean(axis=1)
    E = element_strains(state.X, state.D, model.conn, model.s0).reshape(ne, N_GP, N_STRAIN)
    membrane = E[:, :, :3].mean(axis=1)
    return {"contact pressure [Pa]": pressure, "tread deflection [m]": brush,
            "membrane strain E11": membrane[:, 0], "membrane strain E22": membrane[:, 1],
            "membrane strain 2E12": membrane[:, 2]}


class VtkSeries:
    """A time series of VTU files and the ``.pvd`` index that ParaView opens as one
    animation: ``add(t, model, X, D, cell_data)`` writes ``<name>_<k>.vtu``, ``close()``
    the index ``<name>.pvd`` (also written after every frame, so an interrupted run
    leaves a readable series)."""

    def __init__(self, folder, name):
        import os
        self.folder, self.name = folder, name
        os.makedirs(folder, exist_ok=True)
        self.frames = []

    def add(self, t, model, X, D, cell_data=None):
        import os
        k = len(self.frames)
        file = f"{self.name}_{k:05d}.vtu"
        write_vtk(os.path.join(self.folder, file), model, X, D, cell_data=cell_data)
        self.frames.append((float(t), file))
        self.close()
        return file

    def close(self):
        import os
        rows = "\n".join(f'    <DataSet timestep="{t!r}" group="" part="0" file="{f}"/>' for t, f in self.frames)
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")
        path = os.path.join(self.folder, f"{self.name}.pvd")
        with open(path, "w") as fh:
            fh.write(text)
        return path
