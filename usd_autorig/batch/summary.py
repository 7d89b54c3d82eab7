"""
summary.py
----------

The batch's own outputs, rewritten (atomically) as heads finish: ``summary.json`` (every head's
status, exit code, stage, message, seconds in the stages and on its worker, start-up paid, peak
memory, warnings, worker, solver threads and files), ``summary.csv``
(the same, one row per head) and ``index.html`` (a grid of the contact sheets with status,
seconds, warnings and links to each head's files; it reloads itself while the batch runs).
"""

from __future__ import annotations

import csv
import html
import io
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from usd_autorig.batch.worker import HeadResult
from usd_autorig.io.atomic import write_text

__all__ = ["CSV_COLUMNS", "head_row", "write_summary"]

#: the columns of ``summary.csv``, in order
CSV_COLUMNS = ("name", "status", "exit_code", "stage", "message", "input", "seconds", "wall_seconds", "startup_seconds",
               "peak_rss_mb", "warnings", "worker", "threads", "usd", "gltf", "preview", "hero", "report")


def head_row(head: HeadResult | Mapping) -> dict:
    """One head as ``summary.json`` lists it (a pending or running head is a mapping with its
    ``name``, ``input`` and ``status``)."""
    if isinstance(head, Mapping):
        return {"name": head["name"], "input": head["input"], "status": head["status"], "exit_code": None,
                "stage": None, "message": "", "seconds": None, "wall_seconds": None, "stage_seconds": {},
                "startup_seconds": 0.0,
                "peak_rss_mb": None, "warnings": [], "worker": head.get("worker", ""), "threads": None, "files": {}}
    return {"name": head.name, "input": head.input, "status": head.status, "exit_code": head.exit_code,
            "stage": head.stage, "message": head.message,
            "seconds": round(sum(head.seconds.values()), 3) if head.seconds else None, "wall_seconds": head.wall,
            "stage_seconds": dict(head.seconds), "startup_seconds": head.startup, "peak_rss_mb": head.peak_rss_mb,
            "warnings": list(head.warnings), "worker": head.worker, "threads": head.threads or None,
            "files": dict(head.files)}


def _csv(rows: Sequence[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        flat = {k: row.get(k) for k in CSV_COLUMNS}
        flat["warnings"] = " | ".join(row["warnings"])
        for kind in ("usd", "gltf", "preview", "hero", "report"):
            flat[kind] = row["files"].get(kind, "")
        writer.writerow({k: "" if v is None else v for k, v in flat.items()})
    return buf.getvalue()


_STYLE = """
body{font:14px system-ui,sans-serif;margin:1.5em;background:#1e1e1e;color:#ddd}
a{color:#8cf} h1{font-size:1.3em} .counts span{margin-right:1.2em}
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(320px,1fr));gap:14px}
.head{background:#2a2a2a;border-radius:6px;padding:10px;border-left:5px solid #666}
.ok,.skipped{border-left-color:#4a4} .failed{border-left-color:#c44} .running{border-left-color:#ca4}
.head img{width:100%;background:#111;display:block;margin:6px 0}
.status{font-weight:bold;text-transform:uppercase;font-size:.8em} .error{color:#f99;word-break:break-word}
.meta{color:#aaa;font-size:.9em} details{font-size:.85em;color:#cb8}
"""


def _relative(path: str, outdir: Path) -> str:
    rel = os.path.relpath(path, outdir)
    return "/".join(html.escape(part, quote=True) for part in Path(rel).parts)


def _card(row: dict, outdir: Path) -> str:
    e = html.escape
    parts = [f'<div class="head {e(row["status"])}" id="{e(row["name"], quote=True)}">',
             f'<div><b>{e(row["name"])}</b> <span class="status">{e(row["status"])}</span></div>']
    if row["files"].get("preview"):
        src = _relative(row["files"]["preview"], outdir)
        parts.append(f'<a href="{src}"><img src="{src}" alt="contact sheet of {e(row["name"], quote=True)}"></a>')
    if row["status"] == "failed":
        parts.append(f'<div class="error">exit {row["exit_code"]} at {e(str(row["stage"]))}: {e(row["message"])}</div>')
    meta = []
    if row["seconds"] is not None:
        meta.append(f'{row["seconds"]:.2f} s')
    elif row["wall_seconds"]:
        meta.append(f'{row["wall_seconds"]:.2f} s on its worker')
    if row["peak_rss_mb"] is not None:
        meta.append(f'{row["peak_rss_mb"]:.0f} MiB peak')
    if row["worker"]:
        meta.append(e(row["worker"]))
    parts.append(f'<div class="meta">{" · ".join(meta)}</div>')
    links = [f'<a href="{_relative(path, outdir)}">{e(Path(path).name)}</a>'
             for kind, path in sorted(row["files"].items()) if kind != "preview"]
    if links:
        parts.append(f'<div class="links">{" ".join(links)}</div>')
    if row["warnings"]:
        items = "".join(f"<li>{e(w)}</li>" for w in row["warnings"])
        parts.append(f'<details><summary>{len(row["warnings"])} warning(s)</summary><ul>{items}</ul></details>')
    parts.append("</div>")
    return "\n".join(parts)


def _html(rows: Sequence[dict], counts: Mapping[str, int], finished: bool, outdir: Path) -> str:
    e = html.escape
    refresh = "" if finished else '<meta http-equiv="refresh" content="10">'
    tally = "".join(f"<span>{e(k)}: {v}</span>" for k, v in counts.items())
    cards = "\n".join(_card(r, outdir) for r in rows)
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">{refresh}'
            f"<title>usdautorig batch: {e(outdir.name)}</title><style>{_STYLE}</style></head>\n"
            f'<body><h1>usdautorig batch: {e(str(outdir))}</h1>\n<div class="counts">{tally}</div>\n'
            f'<p><a href="summary.json">summary.json</a> <a href="summary.csv">summary.csv</a></p>\n'
            f'<div class="grid">\n{cards}\n</div></body></html>\n')


def write_summary(outdir: str | Path, heads: Sequence[HeadResult | Mapping], *, meta: Mapping,
                  finished: bool) -> dict[str, Path]:
    """Write ``summary.json``, ``summary.csv`` and ``index.html`` in ``outdir``.

    Parameters
    ----------
    outdir : str or Path
        The batch's folder.
    heads : sequence of HeadResult or mapping
        Every head, in the batch's order: results, or ``{"name", "input", "status"}`` for those
        still pending or running.
    meta : mapping
        Run-wide facts for ``summary.json`` (tool, options, workers, seconds so far).
    finished : bool
        Whether the batch is over (the page stops reloading itself).

    Returns
    -------
    dict
        ``json``, ``csv`` and ``html`` to the paths written.
    """
    outdir = Path(outdir).absolute()
    rows = [head_row(h) for h in heads]
    counts: dict[str, int] = {}
    for row in rows:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    body = dict(meta)
    body.update({"finished": finished, "counts": counts, "heads": rows})
    paths = {"json": outdir / "summary.json", "csv": outdir / "summary.csv", "html": outdir / "index.html"}
    write_text(paths["json"], json.dumps(body, indent=2, sort_keys=True) + "\n")
    write_text(paths["csv"], _csv(rows))
    write_text(paths["html"], _html(rows, counts, finished, outdir))
    return paths
