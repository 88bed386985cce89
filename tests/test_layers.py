"""The layers of the code (README, "The layers") and the docs that are examples.

- Which package may import which, read from the import statements of every module
  (at any depth, so a lazy import inside a function counts too).
- tire_core imports without matplotlib, meshio, tqdm, fmpy and pythonfmu installed.
- The doctests of every module run and pass.
"""
import ast
import doctest
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STDLIB = set(sys.stdlib_module_names)

#: layer -> the layers and third-party packages it may import (besides the stdlib)
ALLOWED = {
    "tire_core": {"tire_core", "numpy", "scipy", "numba"},
    "tire_core.cli": {"tire_core", "tire_core.cli", "numpy", "scipy", "numba", "matplotlib", "meshio", "tqdm"},
    "fmu": {"fmu", "tire_core", "numpy", "scipy", "numba", "pythonfmu", "fmpy"},
    "cosim": {"cosim", "fmu", "tire_core", "numpy", "scipy", "numba", "fmpy", "pythonfmu", "matplotlib", "tqdm"},
}
EXTRAS = ("matplotlib", "meshio", "tqdm", "fmpy", "pythonfmu", "dask", "distributed")
#: layer -> optional extras it may import, only inside a function (a lazy import, asked
#: for by a feature that needs it, with an error naming the extra when it is missing):
#: the VTK output of the FMU and of the rig (meshio, the ``io`` extra), the sweep runner
#: (dask, distributed, pyarrow for Parquet, bokeh for the dashboard: the ``sweep`` extra),
#: the flat track's parallel points (tire_core.rig.parallel: dask, distributed)
LAZY = {
    "tire_core": {"meshio", "dask", "distributed"},
    "tire_core.cli": set(),
    "fmu": {"meshio"},
    "cosim": {"meshio", "dask", "distributed", "pyarrow", "bokeh"},
}


def _layer(module):
    """The layer of a dotted module name, or the top-level package of a third-party one."""
    if module.startswith("tire_core.cli") or module == "tire_core.cli":
        return "tire_core.cli"
    return module.split(".")[0]


def _modules():
    for pkg in ("tire_core", "fmu", "cosim"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            yield ".".join(parts), path


def _imports(name, path):
    """Absolute names of everything the module imports (relative imports resolved)."""
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    out = []
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    lazy = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
            for n in ast.walk(f)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno, id(node) in lazy) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                head = base[:len(base) - node.level + 1]
                target = ".".join(head + ([node.module] if node.module else []))
                out += [(target if node.module else f"{target}.{a.name}", node.lineno, id(node) in lazy)
                        for a in node.names]
            else:
                out.append((node.module, node.lineno, id(node) in lazy))
    return out


def test_every_package_imports_only_the_layers_below_it():
    bad = []
    seen = set()
    for name, path in _modules():
        layer = _layer(name)
        seen.add(layer)
        for target, line, in_function in _imports(name, path):
            top = target.split(".")[0]
            if top in STDLIB or top == "__future__":
                continue
            if in_function and top in LAZY[layer]:
                continue
            if _layer(target) not in ALLOWED[layer] and top not in ALLOWED[layer]:
                bad.append(f"{path.relative_to(ROOT)}:{line} ({layer}) imports {target}")
            if layer == "cosim" and _layer(target) == "fmu" and target != "fmu.build":
                bad.append(f"{path.relative_to(ROOT)}:{line} (cosim) imports {target}: only fmu.build, to build "
                           f"the FMU; the FMU's variables and the direct tire are tire_core.interface's")
    assert seen == set(ALLOWED), seen
    assert not bad, "imports across the layers:\n" + "\n".join(bad)


def test_the_layer_check_sees_a_forbidden_import(tmp_path):
    # the checker itself: a core module that imported matplotlib or cosim would be caught
    mod = tmp_path / "bad.py"
    mod.write_text("import matplotlib.pyplot as plt\nfrom cosim import scenarios\nfrom . import road\n"
                   "import meshio\ndef f():\n    import meshio\n")
    found = [(t, lazy) for t, _, lazy in _imports("tire_core.bad", mod)]
    assert sorted(found) == [("cosim", False), ("matplotlib.pyplot", False), ("meshio", False), ("meshio", True),
                             ("tire_core.road", False)]
    assert _layer("cosim") not in ALLOWED["tire_core"] and "matplotlib" not in ALLOWED["tire_core"]
    # an optional extra only lazily: at module level it is forbidden
    assert "meshio" not in ALLOWED["tire_core"] and "meshio" in LAZY["tire_core"]


def test_tire_core_imports_without_the_extras():
    core = [name for name, _ in _modules() if _layer(name) == "tire_core"]
    blocker = "; ".join(f"sys.modules[{m!r}] = None" for m in EXTRAS)
    code = f"import sys; {blocker}\nimport importlib\nfor m in {core!r}: importlib.import_module(m)\nprint('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]


def _doctest_modules():
    return [name for name, path in _modules() if ">>>" in path.read_text(encoding="utf-8")]


@pytest.mark.parametrize("name", _doctest_modules())
def test_doctests_pass(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert res.attempted > 0, f"{name}: no examples found"
    assert res.failed == 0, f"{name}: {res.failed} of {res.attempted} doctest examples failed (run python -m doctest -v)"
