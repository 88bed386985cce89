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
