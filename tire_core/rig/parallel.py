"""The flat-track points on Dask distributed (issue 17: "the sweep runs in parallel").

:func:`~tire_core.rig.flattrack.flat_track` with ``workers`` > 1 or a ``scheduler``
sends its points here.  The engine is the one the scenario sweeps use (cosim.sweep,
issue 18): a :class:`distributed.LocalCluster` of ``workers`` processes, one thread
each (numba, BLAS and OpenMP held to one thread in them, :data:`WORKER_CONFIG`), or an
existing cluster at ``scheduler`` ("tcp://host:8786"), whose workers need ShellTire
installed (``pip install -e ".[sweep]"``).

* The tire and the rig's settings go to every worker once (scattered), and each
  worker process keeps one :class:`~tire_core.rig.context.Rig` per sweep
  (:data:`_RIGS`): its one inflation per pressure, press-down curves, static presses
  per camber and deflection and free-rolling slips serve every point that process
  runs, as the serial sweep's rig serves all of them.
* One task per point (:func:`~tire_core.rig.flattrack.run_entry`, the serial sweep's
  own step): the points are independent runs, so a point gives the same result in a
  worker as in the serial sweep (tests/test_flattrack_parallel.py: to the bit on 48 x 10).
* A point that raises comes back recorded with its error; a worker that dies
  (``KilledWorker``: the local scheduler is told ``allowed-failures: 0``) fails its
  point alike; the sweep goes on either way.
* The Dask dashboard's address is printed; the progress callback gets the share of
  points done.

Dask is imported only inside the functions that need it (tests/test_layers.py: an
optional extra of tire_core, lazily).
"""
import os
import re
import time
import uuid
from dataclasses import dataclass

from ..errors import ModelError

#: the environment of the local cluster's worker processes: one process per worker, one
#: thread each, so no kernel threads on top (numba's parallel kernels, BLAS, OpenMP)
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1"}
#: the Dask configuration of a local cluster, here and in the scenario sweeps
#: (cosim.sweep; bench/bench_sweep.py measures each):
#:
#: * ``WORKER_ENV`` is set before a worker process is spawned (``pre-spawn-environ``):
#:   given as the nanny's ``env`` it came too late for numba, which the spawned process
#:   imports with the parent's main module before the nanny applies it (the workers ran
#:   numba with one thread per core);
#: * without Dask's ``MALLOC_TRIM_THRESHOLD_=65536``: glibc then gives freed memory
#:   back to the system so eagerly that a case took 3x the page faults and 3.5x the
#:   system time (1.0 s more CPU in a 5 s case, 48 x 10); a threshold set in the
#:   shell is kept;
#: * without the worker's statistical profiler, whose thread samples the running
#:   case's stack every 10 ms (0.3-0.5 s CPU per 5 s case; the dashboard's profile page
#:   stays empty).
WORKER_CONFIG = {"distributed.nanny.pre-spawn-environ": dict(WORKER_ENV, MALLOC_TRIM_THRESHOLD_=None),
                 "distributed.worker.profile.enabled": False}
#: what Dask's nanny writes into the environment of the process that runs it (its
#: ``pre-spawn-environ``, besides those of the configuration)
NANNY_ENVIRON = tuple(WORKER_ENV) + ("MALLOC_TRIM_THRESHOLD_", "PYTHONHASHSEED")
#: a scheduler address: protocol://host:port (Dask's protocols)
ADDRESS = re.compile(r"^(tcp|tls|ucx|ws|wss|inproc)://[^\s/:]+(:\d{1,5})?$")
#: how long the client waits for a scheduler to answer [s]
CONNECT_TIMEOUT = 20.0
#: per worker process: the rig of each sweep (its token), at most this many kept
_RIGS = {}
KEEP_RIGS = 2


def require_distributed():
    """Import dask.distributed, or say how to install it."""
    try:
        import distributed
    except ImportError as exc:
        raise ModelError(f"the parallel flat track (workers > 1 or a scheduler) needs Dask distributed ({exc}): "
                         f"install the extra with pip install -e \".[sweep]\", or run it serially (workers = 1)"
                         ) from None
    return distributed


def check_runner(workers=None, scheduler=None):
    """The number of local workers (1: serial) of ``workers`` and ``scheduler``, or a
    ModelError naming the bad value: ``workers`` an integer >= 1, ``scheduler`` an
    address such as "tcp://host:8786", not both."""
    if workers is not None:
        try:
            ok = int(workers) == workers and int(workers) >= 1
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ModelError(f"workers = {workers!r} must be an integer >= 1")
    if scheduler is not None:
        if not isinstance(scheduler, str) or not ADDRESS.match(scheduler.strip()):
            raise ModelError(f"scheduler = {scheduler!r} is not a Dask scheduler address such as "
                             f"tcp://host:8786")
        if workers is not None and int(workers) != 1:
            raise ModelError(f"workers = {workers!r} is for a local cluster; the cluster at {scheduler} has its "
                             f"own workers")
    return 1 if workers is None else int(workers)


@dataclass(frozen=True)
class RigSpec:
    """What a worker needs to rebuild the sweep's rig: the tire itself (its arrays, as
    the client built it), the rig's settings, and a token naming the sweep."""
    token: str
    tire: object
    config: object


def worker_rig(spec):
    """The rig of ``spec`` in this process: built once per sweep and kept, so that its
    inflations, press-downs and free-rolling slips serve every point the process runs."""
    from .context import Rig
    rig = _RIGS.get(spec.token)
    if rig is None:
        while len(_RIGS) >= KEEP_RIGS:
            _RIGS.pop(next(iter(_RIGS)))
        # the config already holds the tire's own settings under the user's
        # (RigSettings.over_tire), and laying them over again gives the same config
        rig = Rig(spec.tire, settings=spec.config)
        _RIGS[spec.token] = rig
    return rig


def run_task(spec, entry, options):
    """A worker's task: one plan entry on the process's rig; returns (the point, pid)."""
    from .flattrack import run_entry
    return run_entry(worker_rig(spec), entry, options), os.getpid()


def local_cluster(distributed, workers, dashboard_address):
    """A LocalCluster of ``workers`` processes, one thread each, configured by
    :data:`WORKER_CONFIG`, whose scheduler hands a dead worker's task back at once
    (``allowed-failures: 0``).  The nanny sets the workers' environment in this
    process's before it spawns them; it is put back afterwards (:class:`own_environ`)."""
    import dask
    with dask.config.set(dict(WORKER_CONFIG, **{"distributed.scheduler.allowed-failures": 0})), own_environ():
        # the nanny keeps a shallow copy of the configuration for the workers it restarts:
        # the nested settings come back to their defaults when the ``with`` ends, so the
        # worker's own are given as its ``config`` too (dotted keys, set in the worker)
        return distributed.LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                        dashboard_address=dashboard_address, config=dict(WORKER_CONFIG))


def nanny_environ():
    """The values (None: unset) of the environment variables a nanny writes here."""
    import dask
    keys = set(NANNY_ENVIRON) | set(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    return {k: os.environ.get(k) for k in sorted(keys)}


class own_environ:
    """Put back on leaving this process's environment variables that a nanny writes
    (:data:`NANNY_ENVIRON` and the configuration's ``pre-spawn-environ``) as they were
    on entering, or in ``saved``.  Dask's nanny sets the workers' environment in the
    process that runs it, at the start and whenever it restarts a worker that died:
    later subprocesses, such as a serial run, would inherit the workers' settings."""

    def __init__(self, saved=None):
        self.saved = saved

    def __enter__(self):
        if self.saved is None:
            self.saved = nanny_environ()
        return self.saved

    def __exit__(self, *exc):
        for k, v in self.saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_points(rig, entries, options, workers=1, scheduler=None, progress=None, say=print,
               dashboard_address=":8787", connect_timeout=CONNECT_TIMEOUT):
    """Run the plan ``entries`` (:func:`~tire_core.rig.flattrack.plan`) of ``rig`` with the
    point ``options`` on Dask: a local cluster of ``workers`` processes, or the cluster at
    ``scheduler``.  Returns the points in the order of ``entries`` and a dict of how they
    ran (workers, scheduler, dashboard, wall time, worker processes used)."""
    from .flattrack import failed_point
    n = check_runner(workers if scheduler is None else None, scheduler)
    distributed = require_distributed()
    w0 = time.perf_counter()
    cluster = None
    environ = nanny_environ()
    if scheduler is None:
        cluster = local_cluster(distributed, n, dashboard_address)
        client = distributed.Client(cluster)
    else:
        try:
            client = distributed.Client(scheduler.strip(), timeout=connect_timeout)
        except (OSError, TimeoutError) as exc:
            raise ModelError(f"scheduler = {scheduler!r}: no Dask scheduler answered there within "
                             f"{connect_timeout:g} s ({type(exc).__name__}: {exc})") from None
    try:
        threads = sum(client.nthreads().values())
        link = client.dashboard_link
        where = f"a local cluster of {n} worker process(es), one thread each" if cluster is not None else \
            f"the cluster at {scheduler} ({threads} thread(s))"
        say(f"flat track: {len(entries)} point(s) on {where}; Dask dashboard at {link}")
        spec = RigSpec(uuid.uuid4().hex, rig.tire, rig.config)
        spec_f = client.scatter(spec, broadcast=True, hash=False)
        futures = {client.submit(run_task, spec_f, e, options, pure=False, key=f"flat-track-point-{i}-{spec.token}"):
                   i for i, e in enumerate(entries)}
        points = [None] * len(entries)
        pids = set()
        done = 0
        for f in distributed.as_completed(list(futures)):
            i = futures[f]
            if f.status == "finished":
                points[i], pid = f.result()
                pids.add(pid)
            else:
                exc = f.exception() if f.status == "error" else f"the task was {f.status} by the cluster"
                points[i] = failed_point(entries[i], exc)
            p = points[i]
            if p.failed:
                say(f"flat track: point {i + 1} ({p.sweep}, {p.load:g} N, kappa {p.kappa:g}, alpha "
                    f"{_deg(p.alpha):g} deg, gamma {_deg(p.gamma):g} deg) failed: {p.error}")
            f.release()
            done += 1
            if progress is not None:
                progress(done / len(entries))
        runner = {"workers": n if cluster is not None else len(client.nthreads()), "threads": threads,
                  "scheduler": "local" if cluster is not None else scheduler, "dashboard": link,
                  "worker processes used": len(pids), "wall [s]": time.perf_counter() - w0}
    finally:
        # a local nanny that restarted a dead worker wrote the workers' environment here again
        with own_environ(environ):
            client.close()
            if cluster is not None:
                cluster.close()
    return points, runner


def _deg(a):
    import math
    return round(math.degrees(a), 9)
