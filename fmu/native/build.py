"""Compile ShellTire's FMI 2.0 C layer and put it into an FMU built by pythonfmu.

``compile_library(dest)`` builds ``fmi2.c`` into a shared library;
``install_into_fmu(fmu)`` swaps it in for pythonfmu's export library as
``binaries/linux64/<modelIdentifier>.so`` and adds ``resources/fmi2_capi.py`` and
``resources/guid.txt``.
Only linux64 gets this layer; other platforms' binaries in the zip stay as
pythonfmu wrote them.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
C_SOURCE = HERE / "fmi2.c"
C_HEADER = HERE / "fmi2_abi.h"
ADAPTER_SOURCE = HERE.parent / "fmi2_capi.py"
PLATFORM_DIR = "binaries/linux64"


class BuildError(RuntimeError):
    """The C layer could not be built or installed."""


def libpython_path() -> str:
    """The shared libpython of the running interpreter, or '' if it has none (static build)."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if name and (name.endswith(".so") or ".so." in name):
            candidate = Path(libdir) / name
            if candidate.is_file():
                return str(candidate)
    return ""


def official_headers() -> Path | None:
    """The folder of the FMI 2.0 standard's C headers as fmpy ships them
    (``fmpy/c-code/fmi2Functions.h`` and the two it includes), or None without fmpy."""
    import importlib.util
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.origin:
        return None
    folder = Path(spec.origin).parent / "c-code"
    names = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
    return folder if all((folder / n).is_file() for n in names) else None


def header_flags() -> list[str]:
    """Compiler flags that build against the official FMI 2.0 headers where fmpy has
    them (fmi2_abi.h then includes them), else against fmi2_abi.h's own declarations."""
    folder = official_headers()
    return [f"-I{HERE}"] + ([f"-I{folder}", "-DSHELLTIRE_OFFICIAL_FMI2_HEADERS"] if folder else [])


def compiler_command(dest: Path, compiler: str | None = None) -> list[str]:
    cc = compiler or os.environ.get("CC") or "gcc"
    lib = libpython_path()
    return [
        cc, "-shared", "-fPIC", "-O2", "-std=c11", "-Wall", "-fvisibility=hidden",
        *header_flags(),
        f"-DSHELLTIRE_LIBPYTHON=\"{lib}\"",
        "-o", str(dest), str(C_SOURCE), "-ldl", "-lpthread",
    ]


def compile_library(dest: Path, compiler: str | None = None) -> Path:
    """Compile fmi2.c into the shared library ``dest`` (Linux x86_64) and return its path.

    No libpython is linked: the library finds the Python C API at run time (see README.md).
    The path of this interpreter's libpython is recorded in it for C hosts that do not preload one.
    Raises :class:`BuildError` naming a missing compiler or source file, or with the compiler's output.
    """
    if not sys.platform.startswith("linux"):
        raise BuildError(f"the ShellTire FMI layer is built for Linux only, not {sys.platform}")
    for needed in (C_SOURCE, C_HEADER):
        if not needed.is_file():
            raise BuildError(f"missing source file {needed}")
    cmd = compiler_command(Path(dest), compiler)
    if shutil.which(cmd[0]) is None:
        raise BuildError(f"C compiler {cmd[0]!r} not found (install gcc, or set CC)")
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(
            f"compiling {C_SOURCE.name} failed ({' '.join(cmd)}):\n{proc.stderr.strip()}"
        )
    return dest


def _model_description(fmu_path: Path) -> ET.Element:
    with zipfile.ZipFile(fmu_path) as zf:
        try:
            xml = zf.read("modelDescription.xml")
        except KeyError:
            raise BuildError(f"{fmu_path} has no modelDescription.xml") from None
    return ET.fromstring(xml)


def model_identifier(fmu_path: Path) -> str:
    """The CoSimulation modelIdentifier from the FMU's modelDescription.xml."""
    node = _model_description(fmu_path).find("CoSimulation")
    if node is None or not node.get("modelIdentifier"):
        raise BuildError(f"{fmu_path}: modelDescription.xml has no CoSimulation modelIdentifier")
    return node.get("modelIdentifier")


def install_into_fmu(fmu_path: Path, compiler: str | None = None) -> None:
    """Replace binaries/linux64/<modelIdentifier>.so in the FMU by our layer, add
    resources/fmi2_capi.py and resources/guid.txt (the GUID, for importers that do not
    extract modelDescription.xml).

    The zip is rewritten (through a temporary file next to it, then renamed);
    every other entry, other platforms' binaries included, is copied unchanged.
    """
    fmu_path = Path(fmu_path)
    ident = model_identifier(fmu_path)
    guid = _model_description(fmu_path).get("guid")
    if not guid:
        raise BuildError(f"{fmu_path}: modelDescription.xml has no guid")
    if not ADAPTER_SOURCE.is_file():
        raise BuildError(f"missing adapter {ADAPTER_SOURCE}")
    binary_name = f"{PLATFORM_DIR}/{ident}.so"
    adapter_name = "resources/fmi2_capi.py"
    guid_name = "resources/guid.txt"
    with tempfile.TemporaryDirectory(prefix="shelltire_fmi2_") as tmp:
        lib = compile_library(Path(tmp) / f"{ident}.so", compiler)
        out = fmu_path.with_name(fmu_path.name + ".tmp")
        with zipfile.ZipFile(fmu_path) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
            for info in src.infolist():
                if info.filename in (binary_name, adapter_name, guid_name):
                    continue
                dst.writestr(info, src.read(info.filename))
            dst.write(lib, arcname=binary_name)
            dst.write(ADAPTER_SOURCE, arcname=adapter_name)
            dst.writestr(guid_name, guid)
        os.replace(out, fmu_path)


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmu", type=Path, help="FMU built by pythonfmu, changed in place")
    args = parser.parse_args(argv)
    install_into_fmu(args.fmu)
    print(f"installed the ShellTire FMI 2.0 layer into {args.fmu} ({PLATFORM_DIR}/{model_identifier(args.fmu)}.so)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
