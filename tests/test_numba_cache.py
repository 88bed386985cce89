"""The kernel cache is keyed to the source (tire_core/numba_cache.py): an edit that a
kernel can reach gives it a new entry, and the same sources in another folder or
another process load the entries compiled before (issue 14: the cache missed edits to
kernels in other files; issue 13: every FMU extraction compiled anew)."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

import tire_core
from tire_core import numba_cache
from tire_core.numba_cache import closure_hash

CORE = Path(tire_core.__file__).resolve().parent


def _copy(dest):
    shutil.copytree(CORE, dest / "tire_core", ignore=shutil.ignore_patterns("__pycache__"))
    return dest / "tire_core"


def _fresh_hash(path, package):
    numba_cache._file_hashes.clear()
    numba_cache._closure_hashes.clear()
    numba_cache._import_lists.clear()
    return closure_hash(path, package)


def test_an_edit_changes_the_key_of_every_kernel_that_can_reach_it_and_no_other(tmp_path):
    pkg = _copy(tmp_path)
    before = {m: _fresh_hash(pkg / f"{m}.py", pkg) for m in ("contact", "road", "director", "element", "model")}
    # the same sources in another folder: the same keys as the tree's own
    assert before["contact"] == _fresh_hash(CORE / "contact.py", CORE)
    with open(pkg / "road.py", "a") as f:     # contact.py imports road.py, director.py does not
        f.write("\n# an edit\n")
    after = {m: _fresh_hash(pkg / f"{m}.py", pkg) for m in before}
    assert after["road"] != before["road"] and after["contact"] != before["contact"]
    assert after["director"] == before["director"] and after["element"] == before["element"]
    # through two imports: model.py -> element.py -> shape.py
    with open(pkg / "shape.py", "a") as f:
        f.write("\n# an edit\n")
    assert _fresh_hash(pkg / "model.py", pkg) != before["model"]
    _fresh_hash(CORE / "contact.py", CORE)


_PROBE = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import tire_core
from tire_core.blocks import solve3
assert tire_core.__file__.startswith(sys.argv[1]), tire_core.__file__
A = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]])
x = np.empty(3)
solve3(A, np.array([1.0, 2.0, 3.0]), x)
st = solve3.stats
print(json.dumps({"hits": sum(st.cache_hits.values()), "misses": sum(st.cache_misses.values()),
                  "x": x.tolist()}))
"""


def _probe(copy, cache):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "NUMBA_CACHE_DIR")}
    env[numba_cache.CACHE_ENV] = str(cache)
    out = subprocess.run([sys.executable, "-c", _PROBE, str(copy.parent)], env=env, capture_output=True,
                         text=True, timeout=300, cwd=copy.parent)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_copy_elsewhere_in_a_new_process_loads_the_kernels_compiled_before(tmp_path):
    cache = tmp_path / "cache"
    first = _probe(_copy(tmp_path / "a"), cache)
    assert first["misses"] == 1 and first["hits"] == 0, first         # compiled, into the empty cache
    assert any((cache / "numba").glob("blocks.solve3-*.nbi"))
    second = _probe(_copy(tmp_path / "b"), cache)                      # another folder, another process
    assert second["hits"] == 1 and second["misses"] == 0, second
    assert np.array_equal(first["x"], second["x"])
    # an edit the kernel can reach: compiled again, into an entry of its own
    edited = _copy(tmp_path / "c")
    with open(edited / "blocks.py", "a") as f:
        f.write("\n# an edit\n")
    third = _probe(edited, cache)
    assert third["misses"] == 1 and third["hits"] == 0, third
    assert len(list((cache / "numba").glob("blocks.solve3-*.nbi"))) == 2


def test_entries_unused_for_the_keeping_time_are_removed_and_this_versions_are_kept(tmp_path):
    folder = tmp_path / "numba"
    folder.mkdir()
    old, new = folder / "contact.assemble_contact-67-0123456789abcdef.py311.nbi", folder / "x.f-1-ab.py311.1.nbc"
    old.write_bytes(b"")
    new.write_bytes(b"")
    other = folder / "notes.txt"        # not a cache file: never touched
    other.write_text("keep")
    long_ago = 1e9                      # 2001
    for p in (old, other):
        os.utime(p, (long_ago, long_ago))
    numba_cache._prune(folder)
    assert not old.exists() and new.exists() and other.exists()
