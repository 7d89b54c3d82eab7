"""
confine.py
----------

What an input file may make us read, and how much: the one rule every reader applies.

* **Confinement.** A file may name other files (an OBJ's ``mtllib`` and ``map_Kd``, a glTF's
  buffer and image URIs, a USD layer's sublayers, references, payloads and asset paths). Only
  those inside the input's own folder are read: each name is resolved (``..`` collapsed,
  symlinks followed) and the result must lie under the input's resolved folder. Anything else
  is skipped with a warning naming it, or refused (:class:`~usd_autorig.errors.InputError`)
  in strict mode. Every file allowed is recorded (:attr:`Confinement.read`), so outputs can be
  checked against all of them (:func:`check_outputs`).
* **Limits.** Declared counts are checked against the bytes that could hold them before
  anything is allocated (:func:`check_count`), the triangle count against ``max_triangles``
  (:data:`DEFAULT_MAX_TRIANGLES`, raised with ``--max-triangles``) and the file size against
  what that many triangles could take (:attr:`Limits.max_bytes`).
* **Outputs never touch inputs.** :func:`check_outputs` compares output paths (resolved, and by
  device and inode, so hard links and symlinks count) with every input file and with each other.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from usd_autorig.errors import InputError, OutputError

__all__ = [
    "DEFAULT_MAX_TRIANGLES",
    "Confinement",
    "Limits",
    "check_count",
    "check_memory",
    "check_outputs",
    "memory_estimate",
    "same_file",
]

log = logging.getLogger(__name__)

#: triangles a head may have unless the user raises it (``--max-triangles``)
DEFAULT_MAX_TRIANGLES = 5_000_000

#: bytes of input file allowed per triangle of the limit (a text OBJ takes about 60 per triangle)
_BYTES_PER_TRIANGLE = 200


@dataclass(frozen=True, slots=True)
class Limits:
    """Resource limits of one load.

    Attributes
    ----------
    max_triangles : int
        The most triangles a head may have (after fan triangulation).
    """

    max_triangles: int = DEFAULT_MAX_TRIANGLES

    @property
    def max_bytes(self) -> int:
        """The largest input file (bytes) read: what ``max_triangles`` could plausibly take."""
        return max(64 << 20, self.max_triangles * _BYTES_PER_TRIANGLE)

    def check_triangles(self, n: int, path: str | Path) -> None:
        """Refuse ``n`` triangles beyond the limit, naming the limit and the flag that raises it."""
        if n > self.max_triangles:
            raise InputError(f"{n} triangles exceed the limit of {self.max_triangles} "
                             "(raise it with --max-triangles)", path)

    def check_size(self, path: str | Path) -> int:
        """The file's size in bytes; refused above :attr:`max_bytes` (sparse files included)."""
        size = os.stat(path).st_size
        if size > self.max_bytes:
            raise InputError(f"the file is {size} bytes, more than the {self.max_bytes} allowed for "
                             f"{self.max_triangles} triangles (raise it with --max-triangles)", path)
        return size


def check_count(count: int, item_bytes: float, available: int, what: str, path: str | Path) -> int:
    """Check a declared count against the bytes that must hold it, before allocating.

    Parameters
    ----------
    count : int
        The count the file declares (e.g. a PLY element count, a glTF accessor count).
    item_bytes : float
        The fewest bytes one item takes in the file (> 0).
    available : int
        Bytes of the file (or buffer) left to hold the items.
    what : str
        The items, for the message (``"vertices"``).
    path : str or Path
        The file, for the message.

    Returns
    -------
    int
        ``count``.
    """
    if count < 0:
        raise InputError(f"declares a negative number of {what} ({count})", path)
    if count * item_bytes > available:
        raise InputError(f"declares {count} {what}, more than its {available} bytes can hold", path)
    return count


#: peak memory of a rig: ``fixed + points * (per point + per point and shape * shapes)``, fitted by
#: ``benchmarks/memory.py`` to the peak RSS of ``rig`` on the ICT identity-0 skin at 10k, 50k and
#: 200k triangles with 84 shapes and at 50k with 8 (2 cores, 24 GB; 2026-12-22): 605, 845, 1774 and
#: 709 MB, fit 539 MB + points * (6437 + 76 * shapes) bytes within 5 MB of each. The constants are
#: the fit raised by about 7 %, so the estimate stays above every measurement (1.06 to 1.08 times).
_BYTES_FIXED = 576 << 20
_BYTES_PER_VERTEX = 7_000
_BYTES_PER_VERTEX_SHAPE = 80


def available_memory() -> int | None:
    """Bytes of memory available to this process (``MemAvailable``, capped by an address-space
    limit), or None when unknown."""
    import resource

    avail = None
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
    except OSError:
        pass
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        avail = soft if avail is None else min(avail, soft)
    return avail


def memory_estimate(n_vertices: int, n_shapes: int) -> int:
    """Bytes of peak memory a rig of ``n_vertices`` points with ``n_shapes`` shapes is expected to take.

    ``_BYTES_FIXED + n_vertices * (_BYTES_PER_VERTEX + _BYTES_PER_VERTEX_SHAPE * n_shapes)``.
    """
    return int(_BYTES_FIXED + n_vertices * (_BYTES_PER_VERTEX + _BYTES_PER_VERTEX_SHAPE * n_shapes))


def check_memory(head, n_shapes: int) -> None:
    """Refuse a head whose rig would need more memory than is available, before the heavy stages.

    The estimate is :func:`memory_estimate`; it is compared with :func:`available_memory`.
    """
    need = memory_estimate(head.n_vertices, n_shapes)
    avail = available_memory()
    if avail is not None and need > avail:
        raise InputError(f"rigging {head.n_vertices} points with {n_shapes} shapes needs about {need >> 20} MB, "
                         f"more than the {avail >> 20} MB available (use a lighter head or fewer --shapes)",
                         head.path)


def same_file(a: Path, b: Path) -> bool:
    """Whether two paths are one file: equal resolved paths, or the same device and inode."""
    if a.resolve() == b.resolve():
        return True
    try:
        sa, sb = a.stat(), b.stat()
    except OSError:
        return False
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)


def check_outputs(outputs: Iterable[str | Path | None], inputs: Iterable[str | Path] = ()) -> None:
    """Refuse outputs that would replace an input or each other (exit 4), before any work.

    Parameters
    ----------
    outputs : iterable of str, Path or None
        Output paths (``None`` entries ignored).
    inputs : iterable of str or Path
        The input and every file it made us read.

    Raises
    ------
    OutputError
        An output is an input (same resolved path, a symlink to it or a hard link of it), or two
        outputs are one file.
    """
    outs = [Path(p).absolute() for p in outputs if p is not None]
    ins = [Path(p).absolute() for p in inputs]
    # each path's identities (resolved path, and device and inode when it exists), computed once:
    # a dataset's thousands of inputs are compared with its outputs in one pass
    seen: dict = {}
    for src in ins:
        for key in _identities(src):
            seen.setdefault(key, src)
    for out in outs:
        src = next((seen[k] for k in _identities(out) if k in seen), None)
        if src is not None:
            what = "the input" if src == ins[0] else f"a file the input reads ({src})"
            raise OutputError(f"the output would overwrite {what}", out)
    taken: dict = {}
    for out in outs:
        keys = _identities(out)
        other = next((taken[k] for k in keys if k in taken), None)
        if other is not None:
            raise OutputError(f"two outputs are one file ({out})", other)
        for key in keys:
            taken[key] = out


def _identities(path: Path) -> tuple:
    """What makes two paths one file: the resolved path, and (device, inode) when it exists."""
    ids: tuple = (path.resolve(),)
    try:
        st = path.stat()
    except OSError:
        return ids
    return (*ids, (st.st_dev, st.st_ino))


class Confinement:
    """The files one input may make us read: those inside its own folder.

    Parameters
    ----------
    path : str or Path
        The input file.
    strict : bool
        Refuse (:class:`InputError`) a name that leads outside instead of skipping it.
    warnings : list of str, optional
        Where skip warnings are appended (a new list when omitted).
    """

    def __init__(self, path: str | Path, *, strict: bool = False, warnings: list[str] | None = None):
        self.input = Path(path).absolute()
        self.root = self.input.parent.resolve()
        self.strict = strict
        self.warnings = [] if warnings is None else warnings
        #: every file allowed, the input first (resolved)
        self.read: list[Path] = [self.input.resolve()]

    def inside(self, path: str | Path) -> bool:
        """Whether ``path`` (absolute), resolved with its symlinks, lies inside the input's folder."""
        return Path(path).resolve().is_relative_to(self.root)

    def allow(self, name: str, *, base: str | Path | None = None, what: str = "file") -> Path | None:
        """The file ``name`` as the input names it, if it may be read.

        Parameters
        ----------
        name : str
            The name as written in the file (relative to ``base``, or absolute).
        base : str or Path, optional
            The folder relative names start from (default: the input's folder).
        what : str
            What the name is for the message (``"material library"``, ``"texture"``).

        Returns
        -------
        Path or None
            The resolved path, recorded in :attr:`read`; None (with a warning) when the name
            leads outside the input's folder.
        """
        base = self.input.parent if base is None else Path(base)
        try:
            target = Path(name) if os.path.isabs(name) else base / name
            resolved = target.resolve()
            inside = resolved.is_relative_to(self.root)
            if inside:
                resolved.exists()  # raises for a name too long (a missing file is the reader's to report)
        except (OSError, ValueError):  # a name too long, a NUL byte, a symlink loop
            shown = name if len(name) <= 60 else name[:57] + "..."
            self.warnings.append(f"{what} '{shown}' cannot be resolved; skipped")
            return None
        if inside:
            if resolved not in self.read:
                self.read.append(resolved)
            return resolved
        self.refuse(name, what)
        return None

    def refuse(self, name: str, what: str) -> None:
        """Skip ``name`` with a warning, or raise in strict mode."""
        shown = name if len(name) <= 120 else name[:117] + "..."
        message = f"{what} '{shown}' lies outside the input's folder"
        if self.strict:
            raise InputError(f"{message} (refused: --strict)", self.input)
        warning = f"{message}; skipped"
        if warning not in self.warnings:
            self.warnings.append(warning)
