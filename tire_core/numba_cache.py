"""Where numba keeps tire_core's compiled kernels: keyed to their source, not to a path.

numba's own cache (``cache=True``) sits next to each source file and is keyed by that
file's path and modification time.  That has two faults here:

- an edit to a kernel in another file is missed: the contact kernel inlines
  ``road.closest_point``, so an edit to road.py left contact.py's cached machine code in
  use, stale;
- the same sources in another folder compile again: every FMU extraction (fmpy extracts
  to a new temporary folder for each run) and the FMU beside the source tree.

So tire_core registers a cache locator of its own, ahead of numba's.  A kernel in a
tire_core module is cached under one folder, ``$SHELLTIRE_CACHE_DIR/numba`` (default
``~/.cache/shelltire/numba``, or under ``$XDG_CACHE_HOME``), and its entry is named and
stamped with a hash of the module's source together with every tire_core module it
imports, directly or not (``closure_hash``).  An edit anywhere a kernel can reach gives
it a new entry, so stale code cannot run; identical sources anywhere (an FMU extraction,
a copy) find the same entry.  numba keeps one entry per signature and CPU as before.
Entries no kernel of this version uses and that have not been used for ``KEEP_DAYS``
are removed at import.  Where the folder cannot be written, numba's own locators are used.

This module uses numba's cache-locator interface (``numba.core.caching._CacheLocator`` and
the list ``CacheImpl._locator_classes``, named ``_CacheImpl`` before numba 0.59); with a
numba that lacks it, numba's own cache is used.
"""
import hashlib
import os
import re
import time
from pathlib import Path

CACHE_ENV = "SHELLTIRE_CACHE_DIR"
KEEP_DAYS = 30.0                # unused entries older than this are removed
PACKAGE_DIR = Path(__file__).resolve().parent


def cache_root():
    """The folder of ShellTire's caches: $SHELLTIRE_CACHE_DIR, else
    $XDG_CACHE_HOME/shelltire, else ~/.cache/shelltire."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "shelltire"


_import_lists = {}


def _imports(path):
    """The tire_core modules (file stems) that the module at ``path`` imports (each file
    parsed once per process)."""
    found = _import_lists.get(path)
    if found is None:
        found = _import_lists[path] = _parse_imports(path)
    return found


_FROM = re.compile(r"^[ \t]*from[ \t]+(\.+|tire_core\.?)([\w.]*)[ \t]+import[ \t]+\(?([\w, \t]*)", re.M)
_IMPORT = re.compile(r"^[ \t]*import[ \t]+tire_core\.(\w+)", re.M)


def _parse_imports(path):
    """Read from the text, not a parse: at any depth (a lazy import in a function counts),
    and a line in a docstring that looks like an import only adds to the key (safe)."""
    text = path.read_text(encoding="utf-8", errors="replace")
    found = set(_IMPORT.findall(text))
    for dots, module, names in _FROM.findall(text):
        if dots.startswith(".") and len(dots) > 1:
            continue                    # from the parent package: not a tire_core module
        first = module.lstrip(".").split(".")[0]
        if first:
            found.add(first)
        else:                           # from . import a, b
            found.update(n.strip() for n in names.split(",") if n.strip())
    return found


_file_hashes = {}
_closure_hashes = {}


def _file_hash(path):
    h = _file_hashes.get(path)
    if h is None:
        h = _file_hashes[path] = hashlib.sha256(path.read_bytes()).hexdigest()
    return h


def closure_hash(path, package_dir=PACKAGE_DIR):
    """sha256 over the source of the module at ``path`` and of every module of
    ``package_dir`` that it imports, directly or through others."""
    path = Path(path).resolve()
    key = (path, package_dir)
    if key not in _closure_hashes:
        seen, todo = set(), [path]
        while todo:
            p = todo.pop()
            if p in seen or not p.is_file():
                continue
            seen.add(p)
            todo.extend(package_dir / f"{name}.py" for name in _imports(p))
        digest = hashlib.sha256()
        for p in sorted(seen):
            digest.update(f"{p.relative_to(package_dir)}:{_file_hash(p)}\n".encode())
        _closure_hashes[key] = digest.hexdigest()
    return _closure_hashes[key]


def _locator_class():
    from numba.core.caching import _CacheLocator

    class SourceKeyedLocator(_CacheLocator):
        """Cache tire_core kernels in one folder, keyed by their source closure."""

        def __init__(self, py_func, py_file):
            self._lineno = py_func.__code__.co_firstlineno
            self._hash = closure_hash(py_file)
            self._path = str(cache_root() / "numba")

        def get_cache_path(self):
            return self._path

        def get_source_stamp(self):
            return self._hash

        def get_disambiguator(self):
            return f"{self._lineno}-{self._hash[:16]}"

        @classmethod
        def from_function(cls, py_func, py_file):
            try:
                if Path(py_file).resolve().parent != PACKAGE_DIR:
                    return None
                self = cls(py_func, py_file)
                self.ensure_cache_path()
            except OSError:
                return None     # not writable: numba's own locators
            return self

    return SourceKeyedLocator


def _prune(folder, keep_days=KEEP_DAYS):
    """Remove cache files not written or touched for ``keep_days`` (``install`` touches
    this version's at every import)."""
    cutoff = time.time() - keep_days * 86400.0
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for e in entries:
        try:
            if e.name.endswith((".nbi", ".nbc")) and e.stat().st_mtime < cutoff:
                os.unlink(e.path)
        except OSError:
            pass


def install():
    """Put the source-keyed locator first in numba's list (idempotent), touch this
    version's index files so that pruning keeps them, and prune old entries."""
    from numba.core import caching
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list):   # a numba without the locator interface: its own cache
        return
    if any(getattr(c, "_shelltire", False) for c in classes):
        return
    cls = _locator_class()
    cls._shelltire = True
    classes.insert(0, cls)
    folder = cache_root() / "numba"
    stamps = {p.stem: closure_hash(p)[:16] for p in PACKAGE_DIR.glob("*.py")}
    try:
        now = time.time()
        for e in os.scandir(folder):
            mod = e.name.split(".", 1)[0]
            if e.name.endswith((".nbi", ".nbc")) and mod in stamps and f"-{stamps[mod]}.py" in e.name:
                os.utime(e.path, (now, now))
    except OSError:
        return
    _prune(folder)
