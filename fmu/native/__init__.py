"""ShellTire's own FMI 2.0 co-simulation C layer (fmi2.c) and its build (build.py).

See README.md in this folder.
"""
from .build import BuildError, compile_library, install_into_fmu

__all__ = ["BuildError", "compile_library", "install_into_fmu"]
