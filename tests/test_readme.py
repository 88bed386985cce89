"""The README's Python examples run as written (issue 14: docs that are tested).

Each ```python block is executed on its own, in a fresh namespace, in an empty folder
(``results`` and such are written there), with ``dist/ShellTire.fmu`` in it built from
this tree.  A block that raises fails its test; the checks after it are that the
example did what its comments say it gives.
"""
import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCKS = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(encoding="utf-8"), flags=re.S)


def _id(code):
    first = next(ln for ln in code.splitlines() if ln.startswith(("from", "import")) and "numpy" not in ln)
    return first.split()[1]


def test_the_readme_has_its_examples():
    # the examples that the tests below run: one per layer a user meets
    assert [_id(b) for b in BLOCKS] == ["fmpy", "cosim", "tire_core", "tire_core.tire", "tire_core.tire",
                                        "tire_core.settings"]


@pytest.fixture
def folder(tmp_path, monkeypatch, request):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("k", range(len(BLOCKS)), ids=[f"{k}-{_id(b)}" for k, b in enumerate(BLOCKS)])
def test_a_readme_example_runs(k, folder, request):
    code = BLOCKS[k]
    if "ShellTire.fmu" in code:
        (folder / "dist").mkdir()
        shutil.copy(request.getfixturevalue("fmu_file"), folder / "dist" / "ShellTire.fmu")
    ns = {"__name__": f"readme_{k}"}
    exec(compile(code, f"README.md block {k}", "exec"), ns)
    checks = {
        "fmpy": lambda: ns["res"]["rim.force.z"][-1] > 100.0,             # the tire carries load
        "cosim": lambda: ns["r"].summary["peak Fz [N]"] > 1e3 and (folder / "results").is_dir(),
        "tire_core": lambda: ns["result"].converged,
        "tire_core.tire": lambda: (ns["curve"].force[-1, 2] > 1e3) if "curve" in ns else len(ns["hist"].t) > 10,
        "tire_core.settings": lambda: ns["prony"].size > 3 and abs(ns["eta"] / 0.15 - 1).max() < 0.05,
    }
    assert checks[_id(code)](), f"README block {k} ran but did not give what it says"
