"""Build ``dist/ShellTire.fmu``: the pythonfmu slave, ``tire_core`` bundled into its
resources, the ShellTire FMI layer for linux64 (fmu/native), a manifest of the bundled
files (resources/build_manifest.json, so that a process refuses to mix two builds), and
a validation of the model description with fmpy.

Run: ``python -m fmu build [--out dist/ShellTire.fmu]``.
"""
import argparse
import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SLAVE = HERE / "shelltire_slave.py"
DEFAULT_OUT = Path("dist") / "ShellTire.fmu"


def build(out=DEFAULT_OUT, native=True, validate=True, quiet=False):
    """Build the FMU at ``out`` and return its path.

    ``native``: replace pythonfmu's linux64 library with the ShellTire FMI layer, which
    returns fmi2Error (not fmi2Fatal) for invalid inputs.  ``validate``: check the model
    description with :func:`fmpy.validation.validate_fmu` and raise on any problem.
    """
    from pythonfmu.builder import FmuBuilder
    import tire_core
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    core = Path(tire_core.__file__).resolve().parent
    with tempfile.TemporaryDirectory(prefix="shelltire_fmu_") as tmp:
        # a clean copy of the package: no byte code, no numba cache files
        pkg = Path(tmp) / "tire_core"
        shutil.copytree(core, pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc"))
        path = FmuBuilder.build_FMU(SLAVE, dest=out, project_files=[pkg], canGetAndSetFMUstate=True,
                                    canSerializeFMUstate=True)
    path = Path(path)
    _add_initial_unknowns(path)
    if native:
        from .native.build import install_into_fmu
        install_into_fmu(path)
    _add_manifest(path)
    if validate:
        from fmpy.validation import validate_fmu
        problems = validate_fmu(str(path))
        if problems:
            raise RuntimeError(f"{path}: the model description has {len(problems)} problem(s):\n" + "\n".join(problems))
    if not quiet:
        print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB); model description valid")
    return path


def _rewrite_zip(path, replace):
    """Rewrite the zip at ``path`` with the members in ``replace`` (name -> bytes) new."""
    import zipfile
    tmp = path.with_suffix(".tmp")
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename not in replace:
                dst.writestr(info, src.read(info.filename))
        for name, data in replace.items():
            dst.writestr(name, data)
    tmp.replace(path)


def _add_initial_unknowns(path):
    """List the outputs under ModelStructure/InitialUnknowns, as FMI 2.0 asks for outputs
    whose initial value is calculated (pythonfmu writes only ModelStructure/Outputs).
    (resources/guid.txt, the GUID for our FMI layer's check, is written with that layer
    by :func:`fmu.native.build.install_into_fmu`.)"""
    import zipfile
    import xml.etree.ElementTree as ET
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    ms = root.find("ModelStructure")
    outs = ms.find("Outputs")
    if ms.find("InitialUnknowns") is None and outs is not None:
        init = ET.Element("InitialUnknowns")
        for u in outs.findall("Unknown"):
            ET.SubElement(init, "Unknown", {"index": u.get("index")})
        children = list(ms)
        ms.insert(children.index(outs) + 1 + sum(c.tag == "Derivatives" for c in children), init)
    ET.indent(root)
    _rewrite_zip(path, {"modelDescription.xml": ET.tostring(root, encoding="UTF-8", xml_declaration=True)})


def build_manifest(resources_dir):
    """sha256 of each bundled code and data file under an FMU's resources folder (see
    :func:`fmu.shelltire_slave.build_manifest`, which the FMU itself uses)."""
    from .shelltire_slave import build_manifest as manifest
    return manifest(resources_dir)


def _add_manifest(path):
    """Write resources/build_manifest.json: the FMU compares it, file by file, with the
    code a process has already imported, and refuses to run another build's code."""
    import json
    import zipfile
    from .shelltire_slave import MANIFEST
    with tempfile.TemporaryDirectory(prefix="shelltire_manifest_") as tmp, zipfile.ZipFile(path) as z:
        z.extractall(tmp, [n for n in z.namelist() if n.startswith("resources/")])
        manifest = build_manifest(Path(tmp) / "resources")
    _rewrite_zip(path, {f"resources/{MANIFEST}": json.dumps(manifest, indent=1, sort_keys=True).encode()})


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m fmu", description="Build the ShellTire FMU")
    sub = ap.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="write the FMU (default dist/ShellTire.fmu)")
    b.add_argument("--out", default=str(DEFAULT_OUT), help="FMU file to write")
    b.add_argument("--no-native", action="store_true",
                   help="keep pythonfmu's own FMI library (every Python error then becomes fmi2Fatal)")
    a = ap.parse_args(argv)
    try:
        build(a.out, native=not a.no_native)
    except Exception as exc:   # a command line tool: say what went wrong, exit non-zero
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0
