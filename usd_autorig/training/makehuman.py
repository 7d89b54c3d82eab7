"""
makehuman.py
------------

MakeHuman ground truth: the muscle template matched to the hm08 base mesh, so that one template
serves any head cut or vertex order.

``build_mh.py`` writes, beside each head, the hm08 base-mesh vertex of every head vertex
(``head_vertex_to_base_vertex``, :func:`read_base_vertex`). The MakeHuman template records the
same for its reference head (``topology.base_vertex``); with both, every anchor of the template is
re-indexed onto the head (:func:`remap_template`) and the muscles placed (:func:`makehuman_muscles`).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig.errors import InputError
from usd_autorig.muscles.model import Muscle
from usd_autorig.training.templates import load_template, template_muscles

__all__ = ["read_base_vertex", "remap_template", "makehuman_template", "makehuman_muscles"]


def read_base_vertex(path) -> NDArray[np.int64] | None:
    """The hm08 base-mesh vertex of every head vertex, from the metadata beside a MakeHuman head.

    ``build_mh.py`` writes, next to each ``<stem>.obj``, a ``<stem>.json`` whose
    ``head_vertex_to_base_vertex`` lists, for each vertex of the OBJ in file order, its index in
    the MakeHuman hm08 base mesh.

    Parameters
    ----------
    path : str or Path
        The head's mesh file.

    Returns
    -------
    (n,) int64 or None
        The mapping, or None when there is no such metadata.

    Raises
    ------
    InputError
        The metadata file exists but cannot be read or holds a malformed mapping.
    """
    meta = Path(path).with_suffix(".json")
    if not meta.is_file():
        return None
    try:
        data = json.loads(meta.read_text())
    except (OSError, ValueError) as error:
        raise InputError(f"cannot read the MakeHuman metadata: {error}", meta) from error
    if not isinstance(data, dict) or "head_vertex_to_base_vertex" not in data:
        return None
    ids = np.asarray(data["head_vertex_to_base_vertex"])
    if ids.ndim != 1 or ids.size == 0 or not np.issubdtype(ids.dtype, np.integer) or ids.min() < 0:
        raise InputError("head_vertex_to_base_vertex must be a list of non-negative vertex ids", meta)
    return ids.astype(np.int64)


def remap_template(template: dict, base_vertex, faces) -> dict:
    """The MakeHuman template re-indexed onto a head with another vertex order or cut.

    Parameters
    ----------
    template : dict
        A muscle template (:func:`usd_autorig.training.templates.load_template`) with ``topology.base_vertex``.
    base_vertex : (n,) int
        hm08 base-mesh vertex of each target head vertex.
    faces : (m, 3) int or None
        The target's triangles.

    Returns
    -------
    dict
        A new template (the given one when the mapping is the template's own).

    Raises
    ------
    ValueError
        Duplicate ids in ``base_vertex``, or the head lacks vertices the template is anchored on.

    Notes
    -----
    The template's anchors index the vertices of its reference head, whose hm08 base ids are
    ``template["topology"]["base_vertex"]``; ``base_vertex`` gives the same for the target head.
    Anchor triangles are looked up in ``faces`` (the target's triangulation) to re-derive face
    indices; a triangle the target does not have keeps its vertices and weights with face -1.
    """
    ref = np.asarray(template["topology"]["base_vertex"], dtype=np.int64)
    head = np.asarray(base_vertex, dtype=np.int64)
    if head.ndim != 1:
        raise ValueError(f"base_vertex must be (n,) vertex ids, got shape {head.shape}")
    if len(np.unique(head)) != len(head):
        raise ValueError("base_vertex maps two head vertices to the same base-mesh vertex")
    if np.array_equal(head, ref):
        return template
    size = int(max(ref.max(), head.max())) + 1
    inverse = np.full(size, -1, dtype=np.int64)
    inverse[head] = np.arange(len(head))
    to_head = inverse[ref]
    lookup = {}
    if faces is not None:
        f = np.asarray(faces, dtype=np.int64)
        order = np.argsort(f, axis=1, kind="stable")
        keys = np.take_along_axis(f, order, axis=1)
        for i in range(len(f) - 1, -1, -1):  # the first face wins on duplicates
            lookup[tuple(keys[i].tolist())] = i
    missing: set[int] = set()

    def ids(values) -> list[int]:
        out = to_head[np.asarray(values, dtype=np.int64)]
        missing.update(int(r) for r, h in zip(values, out) if h < 0)
        return [int(x) for x in out]

    def anchor(a: dict) -> dict:
        a = dict(a)
        verts = ids(a["vertices"])
        face = -1
        key = tuple(sorted(verts))
        if key in lookup:
            face = lookup[key]
            fv = [int(x) for x in np.asarray(faces)[face]]
            if len(set(fv)) == 3 and set(fv) == set(verts):  # keep weights with their vertices, in face order
                w = dict(zip(verts, a["barycentric"]))
                verts, a["barycentric"] = fv, [w[x] for x in fv]
        a["vertices"], a["face"] = verts, int(face)
        if "normal_patch" in a:
            a["normal_patch"] = [ids(t) for t in a["normal_patch"]]
        return a

    out = copy.deepcopy(template)
    for rec in out["muscles"]:
        rec["insertion"] = anchor(rec["insertion"])
        rec["origin"] = anchor(rec["origin"])
        rec["property_anchors"] = {k: anchor(a) for k, a in rec["property_anchors"].items()}
    for sph in out["sphincters"].values():
        sph["points"] = [anchor(a) for a in sph["points"]]
    out["mediapipe478"] = [anchor(a) for a in out["mediapipe478"]]
    out["up"]["points"] = [anchor(a) for a in out["up"]["points"]]
    if missing:
        raise ValueError(f"the head lacks {len(missing)} base-mesh vertices the MakeHuman template is anchored on "
                         f"(e.g. base vertex {int(ref[min(missing)])}): it is cut smaller than build_mh.py's head")
    out["topology"] = dict(out["topology"], n_vertices=len(head), base_vertex=head.tolist())
    return out


def makehuman_template(base_vertex=None, faces=None) -> dict:
    """The MakeHuman muscle template for a head of any hm08 vertex order or cut.

    Parameters
    ----------
    base_vertex : (n,) int, optional
        hm08 base-mesh vertex of each head vertex (``head_vertex_to_base_vertex``, see
        :func:`read_base_vertex`; ``np.arange(n)`` for the full base mesh). Default: the
        head cut written by ``build_mh.py``, in its vertex order.
    faces : (m, 3) int, optional
        The head's triangles, used to re-derive the anchor face indices.
    """
    template = load_template("makehuman")
    if base_vertex is None:
        return template
    return remap_template(template, base_vertex, faces)


def makehuman_muscles(vertices, *, base_vertex=None, faces=None, units_per_mm: float = 0.01) -> tuple[Muscle, ...]:
    """Ground-truth muscles of a MakeHuman hm08 head (decimetres by default).

    The template is anchored on hm08 base-mesh vertices: a head whose vertices come in another
    order or another cut than ``build_mh.py``'s must give its ``head_vertex_to_base_vertex``
    mapping (:func:`read_base_vertex` reads it from the metadata beside the mesh).

    Parameters
    ----------
    vertices : (n, 3) float
        The head's vertices (any identity or expression), in file order.
    base_vertex : (n,) int, optional
        hm08 base vertex of each head vertex; without it the head must be ``build_mh.py``'s cut
        (4558 vertices, in its order).
    faces : (m, 3) int, optional
        The head's triangles (fan triangulation of its polygons): with ``base_vertex``, the
        insertion faces are found in them; without them those faces are -1.
    units_per_mm : float
        Mesh units per millimetre (0.01 for MakeHuman's decimetres).

    Returns
    -------
    tuple of Muscle
        :data:`usd_autorig.muscles.specs.MUSCLE_NAMES` then :data:`usd_autorig.muscles.specs.SPHINCTER_NAMES`.
    """
    v = np.asarray(vertices, dtype=np.float64)
    template = makehuman_template(base_vertex, faces)
    n = template["topology"]["n_vertices"]
    if v.ndim != 2 or v.shape != (n, 3):
        hint = ("" if base_vertex is not None
                else "; pass base_vertex (head_vertex_to_base_vertex) for another vertex order or cut")
        raise ValueError(f"vertices must be ({n}, 3) for the MakeHuman template, got {v.shape}{hint}")
    return template_muscles(v, template, units_per_mm=units_per_mm)
