"""
run.py
------

:func:`rig_many`: a whole cast of heads on Dask distributed, on a local cluster of worker
processes (``jobs``) or on an existing one (``scheduler``, ``client``).

Each head is one task (:func:`usd_autorig.batch.worker.rig_head`); a head that fails is a result,
not an exception. A worker that dies mid-head (killed, out of memory) has its task re-run by the
scheduler on another worker: the pipeline writes every output under a unique temporary name and
renames it into place only when the head is complete, so a dead attempt leaves no file at any
output path, and its temporary files are swept when the batch ends. The summary
(:mod:`usd_autorig.batch.summary`) is rewritten as heads finish.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import logging
import os
import socket
import time
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path

from usd_autorig import __version__
from usd_autorig.batch.inputs import HeadJob, collect, outputs
from usd_autorig.batch.progress import Progress
from usd_autorig.batch.summary import write_summary
from usd_autorig.batch.worker import HeadResult, rig_head
from usd_autorig.errors import EXIT_FAILURE, AutorigError, OutputError, UsageError
from usd_autorig.io.atomic import check_writable
from usd_autorig.io.confine import DEFAULT_MAX_TRIANGLES
from usd_autorig.pipeline import DEFAULT_SHAPES, input_digest, rig_options

__all__ = ["BatchResult", "rig_many", "up_to_date"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class BatchResult:
    """What :func:`rig_many` did.

    Attributes
    ----------
    heads : tuple of HeadResult
        One per head, in the batch's order.
    outdir : Path
        The batch's folder.
    summary : dict
        ``json``, ``csv``, ``html``: the summary files.
    seconds : dict
        ``cluster`` (starting the local cluster, 0 on an existing one) and ``total``.
    dashboard : str or None
        The Dask dashboard's address, when one is up.
    workers : int
        Worker processes the batch ran on.
    """

    heads: tuple[HeadResult, ...]
    outdir: Path
    summary: dict
    seconds: dict
    dashboard: str | None = None
    workers: int = 0

    @property
    def exit_code(self) -> int:
        """0 when every head is rigged (or was up to date), 1 when some failed."""
        return 0 if all(h.ok for h in self.heads) else EXIT_FAILURE


def _options(job: HeadJob) -> dict:
    """The head's options as its report records them (:func:`usd_autorig.pipeline.rig_options`)."""
    return rig_options(job.shapes, job.predictor, profile=job.profile, jaw=job.jaw, mouth_bag=job.mouth_bag,
                       units=job.units, strict=job.strict, max_triangles=job.max_triangles)


def _written_as_recorded(report: dict, paths: dict[str, Path | None]) -> bool:
    """Whether every file the head's outputs are made of (the rig, its texture folders and
    sidecars, the glb, the sheets) is there with the content its report recorded."""
    recorded = report.get("files_sha256")
    if not isinstance(recorded, dict) or not recorded:
        return False  # a report of an older version: which textures the rig references is unknown
    wanted = {str(p) for k, p in paths.items() if p is not None and k != "report"}
    if not wanted <= set(recorded):
        return False
    return all(Path(path).is_file() and input_digest(path) == digest for path, digest in recorded.items())


def up_to_date(job: HeadJob, outdir: str | Path) -> HeadResult | None:
    """The head as a ``skipped`` result when its outputs exist and its report records this
    tool version, this input's content hash and these options, and every file written with it
    (texture folders and sidecars included) is there unchanged; None otherwise."""
    paths = outputs(job, outdir)
    if not all(p.is_file() for p in paths.values() if p is not None):
        return None
    try:
        report = json.loads(paths["report"].read_text(encoding="utf-8"))
        expected_outputs = {k: None if p is None else str(p) for k, p in paths.items()}
        current = (report.get("tool") == f"usd_autorig {__version__}"
                   and report.get("outputs") == expected_outputs
                   and report.get("options") == _options(job)
                   and report.get("input_sha256") == input_digest(job.input)
                   and _written_as_recorded(report, paths))
    except (OSError, ValueError, AutorigError):
        return None
    if not current:
        return None
    return HeadResult(name=job.name, input=str(job.input), status="skipped", exit_code=0,
                      seconds=dict(report.get("seconds", {})), warnings=tuple(report.get("warnings", ())),
                      files={k: str(p) for k, p in paths.items() if p is not None})


def _sweep(folder: Path) -> None:
    """Remove the temporary files dead attempts left (``.<stem>.<random>.tmp<ext>``, atomic.py's names)."""
    if folder.is_dir():
        for leftover in folder.glob(".*.tmp*"):
            with contextlib.suppress(OSError):
                leftover.unlink() if leftover.is_file() else None


def _threads_by_host(client) -> dict[str, int]:
    """Solver threads per host: its cores over its worker processes (one head at a time each)."""
    found = client.run(lambda: (socket.gethostname(), os.cpu_count() or 1))
    hosts: dict[str, list[int]] = {}
    for host, cores in found.values():
        hosts.setdefault(host, []).append(cores)
    return {host: max(1, cores[0] // len(cores)) for host, cores in hosts.items()}


def _dashboard(client) -> str | None:
    try:
        return client.dashboard_link if "dashboard" in client.scheduler_info().get("services", {}) else None
    except Exception:  # noqa: BLE001 - no dashboard is no error
        return None


def _local_cluster(jobs: int, memory_limit, dashboard: str | None):
    """A local cluster on 127.0.0.1, and whether its dashboard is up (asked for and bokeh there).

    Without a dashboard the scheduler still serves its plain HTTP routes (health, metrics): on a
    free loopback port then, never on Dask's default 8787 of all interfaces.
    """
    from distributed import LocalCluster

    show = dashboard is not None
    if show and importlib.util.find_spec("bokeh") is None:
        log.info("no dask dashboard: bokeh is not installed (the batch extra)")
        show = False
    cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                           memory_limit=memory_limit, dashboard_address=dashboard if show else "127.0.0.1:0",
                           scheduler_kwargs={"dashboard": show}, silence_logs=logging.ERROR)
    return cluster, show


def rig_many(inputs: Iterable[str | Path], outdir: str | Path, client=None, *, shapes: str = DEFAULT_SHAPES,
             predictor: str | None = None, gltf: bool = False, usdz: bool = False, preview: bool = True,
             hero: bool = False, profile: str = "full", jaw: str = "blendshape", mouth_bag: bool = True,
             units: str | None = None, strict: bool = False, max_triangles: int = DEFAULT_MAX_TRIANGLES,
             resume: bool = False, jobs: int | None = None, scheduler: str | None = None,
             threads: int | None = None, memory_limit: str | float | None = "auto",
             dashboard: str | None = "127.0.0.1:0", log_file: str | Path | None = None,
             on_head: Callable[[HeadResult], None] | None = None) -> BatchResult:
    """Rig many heads on Dask distributed.

    Parameters
    ----------
    inputs : iterable of str or Path
        Head files, folders, globs and manifests (:func:`usd_autorig.batch.inputs.collect`).
    outdir : str or Path
        The batch's folder (created): ``<name>/`` per head, ``summary.json``, ``summary.csv``,
        ``index.html``.
    client : distributed.Client, optional
        Run on this client's cluster (left open).
    shapes, predictor, gltf, usdz, preview, hero, profile, jaw, mouth_bag, units, strict, max_triangles
        Options of heads a manifest does not set (as ``usdautorig rig``; ``usdz``: the rig as
        ``.usdz`` rather than ``.usdc``; ``preview``: the contact sheet, ``hero``: the hero sheet;
        ``mouth_bag=False``: ``--no-mouth-bag``; ``strict``, ``max_triangles``: ``--strict``,
        ``--max-triangles``).
    resume : bool
        Skip heads whose outputs exist and whose report records the same input content hash,
        options and tool version.
    jobs : int, optional
        Worker processes of the local cluster (default: the machine's cores).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of an existing Dask scheduler (ignored when ``client`` is given).
    threads : int, optional
        Solver threads per worker process (default: each host's cores over its worker processes).
    memory_limit : str or float, optional
        Per-worker memory limit of the local cluster, as Dask takes it (``"auto"``: the machine's
        memory shared between the workers; ``"4GiB"``; None: no limit).
    dashboard : str, optional
        Where the local cluster's dashboard listens (when bokeh is installed, the ``batch``
        extra); None: no dashboard. The address in use is logged (INFO), in the summary and in
        the result.
    log_file : str or Path, optional
        Append one line per finished head to this file.
    on_head : callable, optional
        Called with each :class:`HeadResult` as it comes.

    Returns
    -------
    BatchResult

    Raises
    ------
    UsageError
        Nothing to rig, bad manifest, clashing names (exit code 2).
    OutputError
        ``outdir`` cannot be written (exit code 4).
    """
    start = time.perf_counter()
    defaults = HeadJob(name="", input=Path(), shapes=shapes, predictor=predictor, gltf=gltf, usdz=usdz,
                       preview=preview, hero=hero, profile=profile, jaw=jaw, mouth_bag=mouth_bag, units=units,
                       strict=strict, max_triangles=max_triangles)
    if max_triangles < 1:
        raise UsageError(f"--max-triangles must be at least 1, not {max_triangles}")
    heads = collect(inputs, defaults)
    if jobs is not None and jobs < 1:
        raise UsageError(f"--jobs must be at least 1, not {jobs}")
    for job in {replace(h, name="", input=Path()) for h in heads}:
        try:  # a misspelt shape, profile or unit or a missing predictor is the batch's usage, not a head's failure
            _options(job)
        except AutorigError as error:
            raise UsageError(str(error)) from None
    outdir = Path(outdir).absolute()
    if outdir.exists() and not outdir.is_dir():
        raise OutputError("is not a folder", outdir)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"cannot create the folder: {error.strerror or error}", outdir) from None
    check_writable(outdir / "summary.json")
    sources = {h.input for h in heads}
    for kind_paths in (outputs(h, outdir) for h in heads):
        for path in kind_paths.values():
            if path is not None and path in sources:
                raise UsageError("an output would replace an input", path)

    results: dict[str, HeadResult] = {}
    _sweep(outdir)
    if resume:
        for job in heads:
            _sweep(outdir / job.name)
            skipped = up_to_date(job, outdir)
            if skipped is not None:
                results[job.name] = skipped
    todo = [h for h in heads if h.name not in results]
    progress = Progress(len(heads), log=log_file)
    meta = {"tool": f"usd_autorig {__version__}", "outdir": str(outdir), "resume": resume,
            "options": {"shapes": shapes, "predictor": predictor, "gltf": gltf, "usdz": usdz, "preview": preview,
                        "hero": hero, "profile": profile, "jaw": jaw, "mouth_bag": mouth_bag, "units": units,
                        "strict": strict, "max_triangles": max_triangles}}
    state = {"running": set(), "workers": 0, "dashboard": None, "cluster": 0.0}

    def summary(finished: bool) -> dict:
        rows = [results.get(h.name) or {"name": h.name, "input": str(h.input),
                                        "status": "running" if h.name in state["running"] else
                                        ("interrupted" if finished else "pending")} for h in heads]
        body = dict(meta, workers=state["workers"], dashboard=state["dashboard"],
                    seconds={"cluster": round(state["cluster"], 3), "elapsed": round(time.perf_counter() - start, 3)})
        return write_summary(outdir, rows, meta=body, finished=finished)

    def record(result: HeadResult) -> None:
        results[result.name] = result
        state["running"].discard(result.name)
        if result.status == "failed":
            progress.clear()
            log.warning("error: %s: exit %d at %s: %s", result.name, result.exit_code, result.stage, result.message)
        progress.head(result)
        summary(False)
        if on_head is not None:
            on_head(result)

    for result in list(results.values()):
        progress.head(result)
    paths = summary(not todo)
    cluster = own_client = None
    try:
        if todo:
            from distributed import Client

            if client is None:
                t0 = time.perf_counter()
                if scheduler:
                    own_client = client = Client(scheduler, timeout="30s")
                else:
                    cluster, shown = _local_cluster(jobs or os.cpu_count() or 1, memory_limit, dashboard)
                    own_client = client = Client(cluster)
                state["cluster"] = time.perf_counter() - t0
            workers = client.scheduler_info().get("workers", {})
            state["workers"] = len(workers)
            state["dashboard"] = _dashboard(client) if cluster is None or shown else None
            if state["dashboard"]:
                progress.clear()
                log.info("dask dashboard: %s", state["dashboard"])
                summary(False)  # the summary gives the address while the batch runs
            plan = threads if threads is not None else _threads_by_host(client)
            meta["cluster"] = {"threads": plan, "workers": {address: {"memory_limit": info.get("memory_limit"),
                                                                      "host": info.get("host")}
                                                            for address, info in sorted(workers.items())}}
            futures = {client.submit(rig_head, job, str(outdir), plan, key=f"usdautorig-{job.name}-{uuid.uuid4().hex[:8]}",
                                     pure=False): job for job in todo}
            _gather(client, futures, state, record, progress)
        paths = summary(True)
    except KeyboardInterrupt:
        summary(True)
        raise
    finally:
        progress.close()
        for folder in [outdir] + [outdir / job.name for job in todo]:
            _sweep(folder)
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()
    return BatchResult(heads=tuple(results[h.name] for h in heads), outdir=outdir, summary=paths,
                       seconds={"cluster": round(state["cluster"], 3), "total": round(time.perf_counter() - start, 3)},
                       dashboard=state["dashboard"], workers=state["workers"])


def _gather(client, futures: dict, state: dict, record: Callable[[HeadResult], None], progress: Progress) -> None:
    """Wait for every head's task, recording each as it finishes (a lost task as a failed head)."""
    from distributed import wait

    pending = set(futures)
    while pending:
        try:
            done, pending = wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        with contextlib.suppress(Exception):  # the running count is cosmetic
            processing = client.processing()
            keys = {k for ks in processing.values() for k in ks}
            state["running"] = {futures[f].name for f in pending if f.key in keys}
        for future in done:
            job = futures[future]
            try:
                result = future.result()
            except Exception as error:  # noqa: BLE001 - the task itself was lost (e.g. its workers kept dying)
                result = HeadResult(name=job.name, input=str(job.input), status="failed", exit_code=EXIT_FAILURE,
                                    stage="worker", message=f"{type(error).__name__}: {error}")
            record(result)
        progress.draw(len(state["running"]))
