"""Sweeps: a grid of scenario cases run on Dask distributed (issue 18, point 1).

``python -m cosim sweep cleat --speed 20 40 60 --height 0.01 0.02 --pressure 2.0e5 2.5e5
--out results/sweep`` runs every combination of speed, cleat height and inflation
pressure (see ``python -m cosim sweep --help``).

The engine is Dask distributed, nothing home-made: by default a
:class:`dask.distributed.LocalCluster` with one worker process per core, one thread
each (``workers`` overrides the count); ``scheduler="tcp://host:8786"`` uses an existing
cluster instead, whose workers need ShellTire installed (``pip install -e ".[sweep]"``).
The client builds the FMU once (:func:`cosim.scenarios.ensure_fmu`) and sends its bytes
with each case; a worker keeps one copy per FMU content and runs the case in its own
process through the scenario code (:func:`cosim.scenarios.cleat`), the pressure reaching
the FMU as its ``inflation_pressure`` parameter.

Nothing is lost:

* each case has a folder ``<out>/cases/<key>/``, the key a hash of its parameters
  (:func:`case_key`); ``params.json`` (with the GUID of the FMU that runs it) is written
  when the case is sent, and as soon as it finishes the client writes ``record.csv``
  (every communication point, at full precision) and then ``summary.json``, which marks
  the case finished;
* a rerun of the same sweep skips the finished cases (and starts no cluster when
  none is left), also those that another build of the FMU computed: it says how many,
  and the table has each case's FMU GUID (delete a case's folder to recompute it);
* a case that fails -- it raised (a :class:`cosim.master.CosimError`, a ValueError, any
  RuntimeError; anything else, such as fmpy's plain ``Exception`` at instantiation, is
  treated alike and marked unexpected) or its worker died (``KilledWorker``) -- gets its
  error appended to ``error.json`` and is sent again once; a second failure leaves it
  failed and the sweep goes on.  The local cluster's scheduler is told
  ``allowed-failures: 0``, so a dead worker's case comes back at once and is retried
  here, once, not up to three times silently; and no more cases are out than the
  cluster has threads, so a death is blamed on the case that ran, not on one queued
  behind it;
* the sweep's table, ``<out>/sweep.csv`` (and ``sweep.parquet`` when pyarrow is
  installed), is rebuilt from the case folders after every run (:func:`rebuild_table`).

A bar across the cases shows the ETA and done, running and failed counts; the Dask
dashboard's address is printed.  ``<out>/sweep.png`` plots peak Fz, the Fx range
(max - min) and the peak unsprung acceleration against speed, one line per cleat height
and pressure.

Dask is imported here only, inside the functions that need it: the rest of cosim and
tire_core never import it.
"""
import csv
import hashlib
import inspect
import itertools
import json
import os
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tire_core.rig import parallel as P
from tire_core.settings import COSIM_SETTINGS

from . import scenarios as sc

#: the scenarios a sweep can run (their grid axes are the command line's lists)
SCENARIOS = ("cleat",)
#: the inflation pressure [Pa] of a case that does not give one: the FMU's default
DEFAULT_PRESSURE = float(COSIM_SETTINGS.pressure.inflation)
#: the cleat's keyword options a case may carry besides the grid axes (cosim.scenarios.cleat)
CLEAT_OPTIONS = ("width", "approach", "beyond", "coupling", "iterate")
#: how often [s] the bar's running count is refreshed while no case finishes
POLL = 1.0
#: the local workers' environment and Dask configuration, shared with the flat track's
#: runner (tire_core.rig.parallel, which documents them; bench/bench_sweep.py measures each)
WORKER_ENV, WORKER_CONFIG = P.WORKER_ENV, P.WORKER_CONFIG
#: what a case's failure is called in its error.json (anything else is recorded too)
EXPECTED_FAILURES = ("CosimError", "TireError", "ValueError", "RuntimeError", "KilledWorker")


def require_dask():
    """Import dask.distributed, or say how to install it."""
    try:
        import distributed
    except ImportError as exc:
        raise ImportError(f"python -m cosim sweep needs Dask distributed ({exc}): install the extra with "
                          f"pip install -e \".[sweep]\"") from None
    return distributed


# -- the cases ---------------------------------------------------------------------------------
def _floats(name, values, lo=0.0, strict=True, unit=""):
    values = list(values)
    if not values:
        raise ValueError(f"{name} is empty: give at least one value [{unit}]")
    return [sc.check_number(name, v, lo, strict, unit) for v in values]


def grid(scenario="cleat", speeds=(20.0, 40.0), heights=(0.010,), pressures=(DEFAULT_PRESSURE,),
         mesh=sc.DEFAULT_MESH, step=1e-3, **options):
    """The cases of a sweep: every combination of ``speeds`` [km/h], ``heights`` (the
    cleat's [m]) and ``pressures`` (inflation, gauge [Pa]), each a dict of plain values
    (JSON), with the ``mesh``, the communication ``step`` [s] and the cleat's
    ``options`` (:data:`CLEAT_OPTIONS`) passed through.  Duplicates are dropped.

    >>> [c["speed_kmh"] for c in grid(speeds=[20, 40], heights=[0.01], pressures=[2.5e5])]
    [20.0, 40.0]
    """
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario {scenario!r} cannot be swept; sweeps run {SCENARIOS}")
    unknown = sorted(set(options) - set(CLEAT_OPTIONS))
    if unknown:
        raise ValueError(f"unknown cleat option(s) {unknown}; a sweep passes on {CLEAT_OPTIONS}")
    speeds = _floats("speed", speeds, unit="km/h")
    heights = _floats("height", heights, unit="m")
    pressures = _floats("pressure", pressures, strict=False, unit="Pa")
    sc._check_run({"step": step, "mesh": mesh})
    # an option at the scenario's default is left out: a case has one key however it was asked for
    defaults = {k: p.default for f in (sc.run, sc.cleat) for k, p in inspect.signature(f).parameters.items()}
    opts = {k: (bool(v) if k == "iterate" else v if k == "coupling" else float(v)) for k, v in options.items()
            if v is not None and v != defaults.get(k)}
    cases, seen = [], set()
    for h, p, v in itertools.product(heights, pressures, speeds):
        case = {"scenario": scenario, "speed_kmh": v, "height": h, "pressure": p,
                "mesh": [int(mesh[0]), int(mesh[1])], "step": float(step), "options": dict(opts)}
        k = json.dumps(case, sort_keys=True)
        if k not in seen:
            seen.add(k)
            cases.append(case)
    return cases


def case_key(case):
    """The name of a case's folder: 16 hex digits of the SHA-256 of its parameters (as
    canonical JSON).  Not of the FMU's build: an edit to the sources (a new GUID) does
    not make hours of finished cases unfinished; each records its GUID instead."""
    text = json.dumps(case, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def case_name(case):
    return f"{case['scenario']}_{case['speed_kmh']:g}kmh_{case['height'] * 1e3:g}mm_{case['pressure'] / 1e5:g}bar"


def run_case(case, fmu):
    """Run one case in this process with the FMU file ``fmu``; returns ``{"columns":
    {name: array}, "summary": dict}`` (the record at every communication point and the
    scenario's summary).  The sweep's workers call it; so does a serial reference."""
    if case["scenario"] != "cleat":
        raise ValueError(f"scenario {case['scenario']!r} cannot be swept; sweeps run {SCENARIOS}")
    r = sc.cleat(case["speed_kmh"], height=case["height"], mesh=tuple(case["mesh"]), step=case["step"],
                 fmu=fmu, build=False, progress=False, plot=False, name=case_name(case),
                 tire_parameters={"inflation_pressure": case["pressure"]}, **case.get("options", {}))
    return {"columns": {k: np.asarray(v, float) for k, v in r.record.columns.items()}, "summary": r.summary}


def _worker_fmu(digest, data):
    """This machine's copy of the FMU with content hash ``digest`` (written once from
    ``data``, atomically: workers of one machine share it)."""
    folder = Path(tempfile.gettempdir()) / f"shelltire-sweep-{os.getuid()}"
    path = folder / f"ShellTire-{digest}.fmu"
    if not path.exists():
        folder.mkdir(parents=True, exist_ok=True)
        part = path.with_suffix(f".part{os.getpid()}")
        part.write_bytes(data)
        os.replace(part, path)
    return path


def _execute(case, digest, data):
    """A case on a worker: the FMU from its bytes, then :func:`run_case`."""
    return run_case(case, _worker_fmu(digest, data))


# -- the case folders --------------------------------------------------------------------------
def _write_json(path, obj):
    part = path.with_name(path.name + ".part")
    part.write_text(json.dumps(obj, indent=2))
    os.replace(part, path)


def write_record(path, columns):
    """The record as CSV, one column per quantity, at full precision (``%.17g``: the
    numbers read back are the numbers computed)."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], float) for n in names])
    part = path.with_name(path.name + ".part")
    np.savetxt(part, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    os.replace(part, path)
    return path


def read_record(path):
    """A record written by :func:`write_record`: ``{name: array}``."""
    with open(path) as f:
        names = f.readline().rstrip("\n").split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def is_finished(folder):
    """True if the case in ``folder`` finished (its summary is written, after its record)."""
    return (Path(folder) / "summary.json").exists() and (Path(folder) / "record.csv").exists()


def write_case(folder, result):
    """A finished case: its record, then its summary (which marks it finished)."""
    write_record(folder / "record.csv", result["columns"])
    _write_json(folder / "summary.json", result["summary"])


def record_error(folder, attempt, exc, tb=None):
    """Append a failed attempt to the case's error.json; returns the list of them."""
    path = folder / "error.json"
    errors = json.loads(path.read_text()) if path.exists() else []
    errors.append({"attempt": attempt, "type": type(exc).__name__, "message": str(exc),
                   "expected": type(exc).__name__ in EXPECTED_FAILURES, "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
                   "traceback": "".join(traceback.format_tb(tb)) if tb is not None else ""})
    _write_json(path, errors)
    return errors


# -- the table and the plots -------------------------------------------------------------------
TABLE_COLUMNS = ("case", "status", "scenario", "speed [km/h]", "height [m]", "pressure [Pa]", "mesh", "step [s]",
                 "options", "peak Fz [N]", "Fx min [N]", "Fx max [N]", "Fx range [N]", "peak |a_u| [m/s^2]",
                 "peak |a_s| [m/s^2]", "max tire deflection [m]", "simulated [s]", "settled", "run wall [s]",
                 "failed attempts", "last error", "fmu guid")


def _row(folder):
    params = json.loads((folder / "params.json").read_text())
    case = params["case"]
    row = dict.fromkeys(TABLE_COLUMNS)
    row.update({"case": folder.name, "scenario": case["scenario"], "speed [km/h]": case["speed_kmh"],
                "height [m]": case["height"], "pressure [Pa]": case["pressure"],
                "mesh": f"{case['mesh'][0]}x{case['mesh'][1]}", "step [s]": case["step"],
                "options": json.dumps(case.get("options", {}), sort_keys=True), "fmu guid": params.get("fmu guid")})
    errors = json.loads((folder / "error.json").read_text()) if (folder / "error.json").exists() else []
    row["failed attempts"] = len(errors)
    row["last error"] = f"{errors[-1]['type']}: {errors[-1]['message']}" if errors else ""
    if is_finished(folder):
        s = json.loads((folder / "summary.json").read_text())
        fx = s["Fx range [N]"]
        row.update({"status": "done", "peak Fz [N]": s["peak Fz [N]"], "Fx min [N]": fx[0], "Fx max [N]": fx[1],
                    "Fx range [N]": fx[1] - fx[0], "peak |a_u| [m/s^2]": s["peak |a_u| [m/s^2]"],
                    "peak |a_s| [m/s^2]": s["peak |a_s| [m/s^2]"],
                    "max tire deflection [m]": s["max tire deflection [m]"], "simulated [s]": s["simulated [s]"],
                    "settled": s.get("settled"), "run wall [s]": s["run wall [s]"]})
    else:
        row["status"] = "failed" if errors else "not run"
    return row


def rebuild_table(out):
    """The sweep's table from the case folders under ``<out>/cases``: one row per case
    (finished, failed or not run), written to ``<out>/sweep.csv`` and, with pyarrow
    installed, ``<out>/sweep.parquet``.  Returns (rows, files)."""
    out = Path(out)
    folders = sorted(p for p in (out / "cases").glob("*") if (p / "params.json").exists())
    rows = sorted((_row(f) for f in folders),
                  key=lambda r: (r["scenario"], r["mesh"], r["step [s]"], r["options"], r["height [m]"],
                                 r["pressure [Pa]"], r["speed [km/h]"]))
    out.mkdir(parents=True, exist_ok=True)
    path = out / "sweep.csv"
    with open(path.with_name(path.name + ".part"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=TABLE_COLUMNS)
        w.writeheader()
        w.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    os.replace(path.with_name(path.name + ".part"), path)
    files = [path]
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        pyarrow = None
    if pyarrow is not None and rows:
        pyarrow.parquet.write_table(pyarrow.Table.from_pylist(rows), out / "sweep.parquet")
        files.append(out / "sweep.parquet")
    return rows, files


def plot_sweep(rows, path):
    """Peak Fz, the Fx range (max - min) and the peak unsprung acceleration against
    speed, one line per cleat height and pressure (and mesh, step and options, where
    the finished cases have more than one)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    done = [r for r in rows if r["status"] == "done"]
    extra = [k for k in ("mesh", "step [s]", "options") if len({r[k] for r in done}) > 1]
    lines = {}
    for r in done:
        lines.setdefault((r["height [m]"], r["pressure [Pa]"]) + tuple(r[k] for k in extra), []).append(r)
    fig, ax = plt.subplots(3, 1, figsize=(7, 10), sharex=True)
    panels = [("peak Fz [N]", 1e-3, "peak Fz [kN]"), ("Fx range [N]", 1e-3, "Fx range, max − min [kN]"),
              ("peak |a_u| [m/s^2]", 1.0, "peak |unsprung acc.| [m/s²]")]
    for key in sorted(lines):
        rs = sorted(lines[key], key=lambda r: r["speed [km/h]"])
        label = f"cleat {key[0] * 1e3:g} mm, {key[1] / 1e5:g} bar" + "".join(
            f", {k.split(' ')[0]} {v}" for k, v in zip(extra, key[2:]))
        for a, (col, scale, _) in zip(ax, panels):
            a.plot([r["speed [km/h]"] for r in rs], [r[col] * scale for r in rs], "o-", label=label)
    for a, (_, _, ylabel) in zip(ax, panels):
        a.set_ylabel(ylabel)
        a.grid(True, alpha=0.3)
    ax[-1].set_xlabel("speed [km/h]")
    if lines:
        ax[0].legend(fontsize=8)
    failed = [r for r in rows if r["status"] != "done"]
    meshes = sorted({r["mesh"] for r in done})
    steps = sorted({r["step [s]"] for r in done})
    caveats = {sc.fx_caveat({"mesh.n_around": int(m.split("x")[0]), "mesh.n_across": int(m.split("x")[1])})
               for m in meshes} - {""}
    if caveats:               # under the plots, where it hides no point
        fig.text(0.01, 0.005, "\n".join(sorted(caveats)), fontsize=6.5, color="C3", wrap=True)
    fig.suptitle(f"sweep: {len(done)} case(s) done" + (f", {len(failed)} not done" if failed else "") +
                 (f"; mesh {', '.join(meshes)}" if meshes else "") +
                 (f"; communication step {', '.join(f'{h * 1e3:g}' for h in steps)} ms" if steps else "") +
                 "\nquarter vehicle over the cleat: wheel force peaks and unsprung acceleration", fontsize=9)
    fig.tight_layout(rect=(0, 0.03 if caveats else 0, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# -- the sweep ---------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """What a sweep did: ``ran`` cases executed (attempts that finished), ``skipped``
    (finished before), ``failed`` (keys of cases that failed twice), ``retried`` (keys of
    cases sent a second time), the table's ``rows``, the ``files`` written and the
    dashboard's address (None without a cluster)."""
    keys: list
    ran: int = 0
    skipped: int = 0
    failed: list = field(default_factory=list)
    retried: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    files: list = field(default_factory=list)
    dashboard: str = None


def _local_cluster(workers, dashboard_address=":8787"):
    """A LocalCluster of ``workers`` processes (default: one per core), one thread each,
    configured by :data:`WORKER_CONFIG`, whose scheduler hands a dead worker's case back
    at once (``allowed-failures: 0``).  The nanny sets the workers' environment in this
    process's before it spawns them; it is put back afterwards."""
    distributed = require_dask()
    from dask.system import CPU_COUNT
    n = CPU_COUNT if workers is None else int(workers)
    if n < 1:
        raise ValueError(f"workers = {workers!r} must be an integer >= 1")
    return P.local_cluster(distributed, n, dashboard_address)


NANNY_ENVIRON = P.NANNY_ENVIRON
_nanny_environ, _own_environ = P.nanny_environ, P.own_environ


def run_sweep(cases, out, fmu=None, scheduler=None, workers=None, progress=True, plot=True, on_case=None,
              dashboard_address=":8787", say=print, task=None):
    """Run ``cases`` (from :func:`grid`) on Dask distributed, writing each under
    ``<out>/cases/<key>/`` as it finishes; see the module docstring.

    ``fmu``: the FMU file (default: dist/ShellTire.fmu, built if its sources changed);
    ``scheduler``: the address of an existing cluster's scheduler (default: a local
    cluster of ``workers`` processes, one per core); ``on_case(key, status, client)``:
    called on the client after each case's outcome ("done", "retry" or "failed");
    ``task(case, digest, data)``: what a worker runs for a case (default: the case, with
    the FMU from its bytes; the tests put a worker-killing one here).  Returns a
    :class:`SweepResult`; a case that fails twice is in its ``failed``."""
    from fmu.build import fmu_guid
    if scheduler is not None and workers is not None:
        raise ValueError(f"workers = {workers!r} is for the local cluster; the cluster at {scheduler} has its own "
                         f"workers")
    if workers is not None and (int(workers) != workers or workers < 1):
        raise ValueError(f"workers = {workers!r} must be an integer >= 1")
    require_dask()
    out = Path(out)
    fmu = sc.ensure_fmu(fmu)
    guid = fmu_guid(fmu)
    by_key = {case_key(c): c for c in cases}
    result = SweepResult(keys=list(by_key))
    todo, stale = [], 0
    for k, case in by_key.items():
        folder = out / "cases" / k
        if is_finished(folder):
            result.skipped += 1
            stale += json.loads((folder / "params.json").read_text()).get("fmu guid") != guid
            continue
        folder.mkdir(parents=True, exist_ok=True)
        _write_json(folder / "params.json", {"case": case, "fmu guid": guid, "fmu": str(Path(fmu).resolve()),
                                             "name": case_name(case)})
        todo.append(k)
    say(f"sweep: {len(by_key)} case(s), {result.skipped} finished before, {len(todo)} to run; cases under "
        f"{out / 'cases'}")
    if stale:
        say(f"sweep: {stale} of the finished cases were computed by another build of the FMU than {guid} (its "
            f"sources changed since): kept; delete a case's folder to compute it again (sweep.csv, column "
            f"'fmu guid')")
    if todo:
        _run(todo, by_key, out, fmu, scheduler, workers, progress, on_case, dashboard_address, say, result,
             task or _execute)
    result.rows, result.files = rebuild_table(out)
    if plot:
        result.files.append(plot_sweep(result.rows, out / "sweep.png"))
    return result


def _run(todo, by_key, out, fmu, scheduler, workers, progress, on_case, dashboard_address, say, result, task):
    """Send the cases to the cluster and collect them as they finish.  At most as many
    cases are out at a time as the cluster has threads: Dask then never has a case
    waiting on a worker behind another one, so a worker that dies takes the blame
    (``KilledWorker``) for the case it ran, and for no other."""
    distributed = require_dask()
    data = Path(fmu).read_bytes()
    digest = hashlib.sha256(data).hexdigest()[:16]
    cluster = None
    environ = _nanny_environ()
    if scheduler is None:
        cluster = _local_cluster(workers, dashboard_address)
        client = distributed.Client(cluster)
    else:
        client = distributed.Client(scheduler)
    bar = None
    try:
        result.dashboard = client.dashboard_link
        try:
            import bokeh  # noqa: F401 (the dashboard's, on a local scheduler)
            note = ""
        except ImportError:
            note = " (served only with bokeh installed: pip install -e \".[sweep]\")" if cluster is not None else ""
        say(f"sweep: {'a local cluster' if cluster is not None else 'the cluster at ' + scheduler}, "
            f"{len(client.nthreads())} worker(s); Dask dashboard at {result.dashboard}{note}")
        attempts = dict.fromkeys(todo, 0)
        owner = {}                          # future key -> case key
        waiting = list(todo)
        pending = set()
        counts = {"done": result.skipped, "failed": 0}

        def refill():
            room = max(1, sum(client.nthreads().values())) - len(pending)
            while waiting and room > 0:
                k = waiting.pop(0)
                attempts[k] += 1
                f = client.submit(task, by_key[k], digest, data, key=f"case-{k}-{attempts[k]}", pure=False)
                owner[f.key] = k
                pending.add(f)
                room -= 1

        if progress:
            try:
                from tqdm import tqdm
                bar = tqdm(total=len(result.keys), initial=result.skipped, desc="sweep", unit="case")
            except ImportError:       # tqdm is an extra: run without a bar
                bar = None

        def show():
            if bar is not None:
                running = sum(1 for keys in client.processing().values() for key in keys if key in owner)
                bar.set_postfix(done=counts["done"], running=running, failed=counts["failed"], refresh=True)

        def settle(f):
            k = owner.pop(f.key)
            folder = out / "cases" / k
            if f.status == "finished":
                write_case(folder, f.result())
                result.ran += 1
                counts["done"] += 1
                status = "done"
            else:
                exc = f.exception() if f.status == "error" else RuntimeError(
                    f"the task {f.key} was {f.status} by the cluster")
                record_error(folder, attempts[k], exc, f.traceback() if f.status == "error" else None)
                if attempts[k] < 2:
                    result.retried.append(k)
                    waiting.append(k)
                    status = "retry"
                else:
                    result.failed.append(k)
                    counts["failed"] += 1
                    status = "failed"
                message = (f"sweep: case {k} ({case_name(by_key[k])}), attempt {attempts[k]}, failed: "
                           f"{type(exc).__name__}: {exc}" + ("; sending it again" if status == "retry" else ""))
                if bar is not None:
                    bar.write(message)
                else:
                    say(message)
            f.release()
            if bar is not None and status != "retry":
                bar.update(1)
            if on_case is not None:
                on_case(k, status, client)

        refill()
        show()
        while pending:
            try:
                finished, rest = distributed.wait(list(pending), timeout=POLL, return_when="FIRST_COMPLETED")
            except TimeoutError:
                show()
                continue
            for f in finished:
                pending.discard(f)
                settle(f)
            refill()
            show()
    finally:
        if bar is not None:
            bar.close()
        # a local nanny that restarted a dead worker wrote the workers' environment here again
        with _own_environ(environ):
            client.close()
            if cluster is not None:
                cluster.close()
