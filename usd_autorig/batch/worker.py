"""
worker.py
---------

What runs on a batch worker: :func:`rig_head` rigs one head through
:func:`usd_autorig.pipeline.rig` and returns a :class:`HeadResult` whatever happens (a failure
is a result with its exit code, stage and message, never an exception), so one bad head never
stops the others.

Each worker process pays the start-up once (:func:`warm_up`: the stages' imports, MediaPipe's
detector, the predictor file) and keeps it for every later head; the solver's thread count is set
per process (``USD_AUTORIG_THREADS`` and the BLAS pools) so that workers x threads fits the
machine's cores.
"""

from __future__ import annotations

import contextlib
import logging
import os
import resource
import socket
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from usd_autorig.batch.inputs import HeadJob, outputs
from usd_autorig.errors import OutputError, failure_record
from usd_autorig.pipeline import rig
from usd_autorig.threads import ENVIRONMENT, solver_threads

__all__ = ["HeadResult", "rig_head", "warm_up", "worker_id"]

log = logging.getLogger(__name__)

_STATE_LOCK = threading.Lock()
_HEAD_LOCK = threading.Lock()  # one head at a time per process: each report traps its own run's warnings
_WARM: dict[str, float] = {}  # what this process has loaded: "seconds" of the warm-up, "threads" set


@dataclass(frozen=True, slots=True)
class HeadResult:
    """One head's outcome.

    Attributes
    ----------
    name, input : str
        The head's name and its file.
    status : str
        ``"ok"``, ``"failed"`` or ``"skipped"`` (``--resume``: its outputs were up to date).
    exit_code : int
        What ``usdautorig rig`` would have returned for it (0 ok, 1 stage failure, 2 bad input,
        3 no face, 4 unwritable output).
    stage : str or None
        The stage that failed, as the error carries it (one of :data:`usd_autorig.pipeline.STAGES`,
        ``"options"``), ``"setup"`` (an output refused before the run) or ``"worker"``.
    message : str
        The one-line error, empty when it succeeded.
    seconds : dict
        Seconds per stage, as the report's ``seconds`` (a failed head: the stages it finished).
    wall : float
        Seconds of the head on its worker, from the call to the return (start-up included).
    startup : float
        Seconds of the worker's one-off start-up paid during this head (0 when already warm).
    peak_rss_mb : float or None
        Peak resident memory of the worker process while this head ran, MiB.
    warnings : tuple of str
        The run's warnings.
    files : dict
        Output kind (``usd``, ``gltf``, ``preview``, ``hero``, ``report``) to path, for what exists.
    worker : str
        Which worker ran it (its Dask address, or host:pid outside Dask).
    threads : int
        The solver threads of that worker process (:func:`usd_autorig.threads.solver_threads`).
    """

    name: str
    input: str
    status: str
    exit_code: int
    stage: str | None = None
    message: str = ""
    seconds: dict = field(default_factory=dict)
    wall: float = 0.0
    startup: float = 0.0
    peak_rss_mb: float | None = None
    warnings: tuple[str, ...] = ()
    files: dict = field(default_factory=dict)
    worker: str = ""
    threads: int = 0

    @property
    def ok(self) -> bool:
        """Whether the head's outputs are there and current (rigged now or skipped)."""
        return self.status in ("ok", "skipped")


def worker_id() -> str:
    """This process as a worker: its Dask address, or ``host:pid`` outside a Dask worker."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def _limit_threads(threads: int | None) -> None:
    if threads is None or _WARM.get("threads") == threads:
        return
    from threadpoolctl import threadpool_limits

    os.environ[ENVIRONMENT] = str(threads)
    threadpool_limits(limits=threads)  # the BLAS / OpenMP pools numpy and scipy use, for the whole process
    _WARM["threads"] = threads


def warm_up(threads: int | None = None) -> float:
    """Load what every head needs, once per process, and set the solver's thread count.

    Parameters
    ----------
    threads : int, optional
        Threads for this process's solver, delta cut and BLAS (None: leave the defaults).

    Returns
    -------
    float
        Seconds spent loading now (0 when the process was warm already).
    """
    with _STATE_LOCK:
        _limit_threads(threads)
        if "seconds" in _WARM:
            return 0.0
        start = time.perf_counter()
        # warnings go to each head's report and the summary, not to the worker's stderr
        package = logging.getLogger("usd_autorig")
        if not package.handlers:
            package.addHandler(logging.NullHandler())
            package.propagate = False
        from usd_autorig.landmarks.detect import detector
        from usd_autorig.muscles.predictor import default_predictor_path, read_predictor
        from usd_autorig.preload import MODULES, preload

        preload(MODULES).join()
        detector()
        if default_predictor_path().is_file():
            read_predictor(default_predictor_path())
        _WARM["seconds"] = time.perf_counter() - start
        return _WARM["seconds"]


def _reset_peak() -> bool:
    """Reset this process's peak resident memory (Linux ``clear_refs``); False when it cannot."""
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")
        return True
    except OSError:
        return False


def _peak_mb(reset: bool) -> float:
    if reset:
        try:
            for line in Path("/proc/self/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    return round(int(line.split()[1]) / 1024, 1)
        except (OSError, ValueError, IndexError):
            pass
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)  # the process's peak so far


def rig_head(job: HeadJob, outdir: str, threads: int | dict | None = None) -> HeadResult:
    """Rig one head into ``outdir/<name>/``; never raises for a head's own failure.

    Parameters
    ----------
    job : HeadJob
        The head and its options.
    outdir : str
        The batch's folder (the head's folder is created in it).
    threads : int or dict, optional
        Solver threads for this worker process, or a mapping from host name to threads (a farm's
        hosts differ); None leaves the defaults.

    Returns
    -------
    HeadResult
    """
    with _HEAD_LOCK:
        return _rig_head(job, outdir, threads)


def _rig_head(job: HeadJob, outdir: str, threads: int | dict | None) -> HeadResult:
    start = time.perf_counter()
    if isinstance(threads, dict):
        threads = threads.get(socket.gethostname())
    startup = warm_up(threads)
    paths = outputs(job, outdir)
    done: dict[str, float] = {}  # the stages run to the end, with their seconds

    def finished(name: str, index: int, count: int, seconds: float) -> None:
        done[name] = round(seconds, 4)

    reset = _reset_peak()
    status, code, stage, message, report = "ok", 0, None, "", {}
    try:
        paths["usd"].parent.mkdir(parents=True, exist_ok=True)
        result = rig(job.input, paths["usd"], gltf=paths["gltf"], preview=paths["preview"], hero=paths["hero"],
                     report=paths["report"], shapes=job.shapes, predictor=job.predictor, preload=False,
                     on_stage=finished, profile=job.profile, jaw=job.jaw, mouth_bag=job.mouth_bag, units=job.units,
                     strict=job.strict, max_triangles=job.max_triangles)
        report = result.report
    except Exception as error:  # noqa: BLE001 - every failure of one head is that head's result
        status = "failed"
        record = failure_record(error)  # what rig()'s failure report says: message, exit code, the error's stage
        code, message = record["exit_code"], record["error"]
        # no stage: refused before the run began (an output path), or the worker itself failed
        stage = record["stage"] or ("setup" if isinstance(error, OutputError) else "worker")
    if status == "failed":
        with contextlib.suppress(OSError):
            paths["usd"].parent.rmdir()  # no folder left when it holds nothing (no report, no older outputs)
    # a failed head leaves its failure report alone (ok false, error, exit_code, stage), which rig() wrote
    kept = paths if status == "ok" else {"report": paths["report"]}
    files = {k: str(p) for k, p in kept.items() if p is not None and p.is_file()}
    return HeadResult(name=job.name, input=str(job.input), status=status, exit_code=code, stage=stage,
                      message=message, seconds=dict(report.get("seconds", done)),
                      wall=round(time.perf_counter() - start, 4), startup=round(startup, 4),
                      peak_rss_mb=_peak_mb(reset), warnings=tuple(report.get("warnings", ())), files=files,
                      worker=worker_id(), threads=solver_threads())
