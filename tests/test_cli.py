"""The command lines run end to end and write what they promise (small meshes)."""
import csv
import os

import numpy as np
import pytest

from tire_core.cli import demo, press


def test_press_cli_writes_curves_patches_and_vtk(tmp_path):
    out = tmp_path / "press"
    assert press.main(["--tire", "paper", "--around", "32", "--across", "8", "--steps", "3", "--out", str(out)]) == 0
    for f in ("force_deflection.csv", "force_deflection.png", "patch.png", "patch_0bar.csv", "patch_2bar.csv",
              "tire_flat_35mm.vtu", "tire_cleat_35mm.vtu"):
        assert (out / f).stat().st_size > 0, f
    rows = list(csv.DictReader(open(out / "force_deflection.csv")))
    for road in ("flat", "cleat"):
        F = np.array([float(r["Fz [N]"]) for r in rows if r["road"] == road])
        d = np.array([float(r["deflection [m]"]) for r in rows if r["road"] == road])
        assert np.isclose(d[-1], 0.035) and F[-1] > 3e3 and np.all(np.diff(F) > 0)
    import meshio
    m = meshio.read(out / "tire_flat_35mm.vtu")
    assert m.points.shape == (32 * 9, 3) and "displacement" in m.point_data
    assert np.isclose(m.point_data["displacement"][:, 2].min(), -0.035, atol=0.01)


def test_demo_cli_writes_the_sze_benchmarks(tmp_path):
    assert demo.main(["--out", str(tmp_path)]) == 0
    rows = list(csv.reader(open(tmp_path / "end_shear.csv")))
    assert len(rows) == 21 and abs(float(rows[-1][2]) - 6.698) < 0.07
    assert os.path.getsize(tmp_path / "roll_up.png") > 0


def test_cleat_cli_writes_histories_and_plot(tmp_path):
    from tire_core.cli import cleat
    out = tmp_path / "cleat"
    assert cleat.main(["--around", "24", "--across", "6", "--speed", "20", "--distance", "0.01",
                       "--dt", "2e-4", "--out", str(out)]) == 0
    runs = {}
    for rig in ("prescribed", "free"):          # both rigs by default, the file names say which
        rows = list(csv.DictReader(open(out / f"cleat_20kmh_{rig}.csv")))
        assert len(rows) == 9
        t = np.array([float(r["t [s]"]) for r in rows])
        assert np.allclose(np.diff(t), 2e-4)
        Fz = np.array([float(r["Fz [N]"]) for r in rows])
        assert np.all(Fz > 1e3)          # the tire stands on the ground at 20 mm deflection
        runs[rig] = Fz, np.array([float(r["omega [rad/s]"]) for r in rows])
    (Fz_p, w_p), (Fz_f, w_f) = runs["prescribed"], runs["free"]
    assert np.all(w_p == w_p[0]) and np.ptp(w_f) > 0     # prescribed spin; the free one moves
    assert w_f[0] == pytest.approx(w_p[0], rel=1e-3)      # from the same free-rolling start
    assert Fz_f[0] == pytest.approx(Fz_p[0], rel=1e-3)
    assert (out / "cleat.png").stat().st_size > 0


def test_cleat_cli_writes_a_vtk_time_series(tmp_path):
    """--vtk N writes every N-th step as a VTU file and a .pvd index that lists them in
    time order; each frame reads back with meshio with the mesh's points and cells, the
    displacement, and the cell fields, and the tread carries contact pressure in it
    (the tire stands on the ground)."""
    import xml.etree.ElementTree as ET
    meshio = pytest.importorskip("meshio")
    from tire_core.cli import cleat
    out = tmp_path / "cleat"
    assert cleat.main(["--around", "24", "--across", "6", "--speed", "20", "--distance", "0.01", "--rig", "free",
                       "--dt", "2e-4", "--vtk", "4", "--out", str(out)]) == 0
    pvd = out / "vtk" / "cleat_20kmh_free.pvd"
    sets = ET.parse(pvd).getroot().findall("./Collection/DataSet")
    assert len(sets) == 3                                   # steps 1, 5, 9 of 9
    times = [float(d.get("timestep")) for d in sets]
    assert times == sorted(times) and times[1] - times[0] == pytest.approx(4 * 2e-4)
    for d in sets:
        m = meshio.read(pvd.parent / d.get("file"))
        assert m.points.shape == (24 * 7, 3) and m.cells[0].data.shape == (24 * 6, 4)
        assert np.abs(m.point_data["displacement"]).max() > 1e-3
        cd = {k: v[0] for k, v in m.cell_data.items()}
        for k in ("contact pressure [Pa]", "tread deflection [m]", "membrane strain E11", "membrane strain E22",
                  "membrane strain 2E12"):
            assert cd[k].shape == (24 * 6,) and np.all(np.isfinite(cd[k])), k
        assert cd["contact pressure [Pa]"].max() > 1e4 and cd["contact pressure [Pa]"].min() == 0.0
    with pytest.raises(SystemExit) as exc:                 # a negative interval is refused at once
        cleat.main(["--vtk", "-1", "--out", str(out)])
    assert exc.value.code == 2


def test_cleat_cli_writes_an_animation(tmp_path):
    """--animate N writes a GIF of every N-th step: the right number of frames, and
    frames that differ (the tire rolls)."""
    pytest.importorskip("matplotlib")
    from PIL import Image, ImageChops
    from tire_core.cli import cleat
    out = tmp_path / "cleat"
    assert cleat.main(["--around", "24", "--across", "6", "--speed", "20", "--distance", "0.01", "--rig", "free",
                       "--dt", "2e-4", "--animate", "4", "--out", str(out)]) == 0
    gif = Image.open(out / "cleat_20kmh_free.gif")
    assert gif.n_frames == 3                              # steps 1, 5, 9 of 9
    gif.seek(0)
    first = gif.convert("RGB")
    gif.seek(2)
    assert ImageChops.difference(first, gif.convert("RGB")).getbbox() is not None
