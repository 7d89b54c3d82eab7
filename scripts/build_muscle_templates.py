"""Build the shipped muscle templates (usd_autorig/_data/muscle_template_{ict,makehuman}.json).

usage: python scripts/build_muscle_templates.py [--shared ../shared] [--out usd_autorig/_data] [--depths-only]

1. ICT-FaceKit: our landmark stage (usd_autorig.landmarks.stage.detect_landmarks) on the generic neutral
   head skin gives MediaPipe's 478 points on the ICT topology; they are made mirror-symmetric (the
   neutral is symmetric about x = 0). Each muscle of docs/muscles.md (muscle set) takes its insertion and the skin
   anchor of its origin from its MediaPipe anchors; the origin is pushed inward along the local skin
   normal by the soft-tissue depth of usd_autorig.muscles.skull.DEPTH_TABLE interpolated at the anchor.
   Property anchors (skin points whose distances to the muscle ends give its fall-off radii, cone
   angle, zone length/width/margin on any identity) are placed from the default properties of usd_autorig.muscles.specs.
2. MakeHuman: the ICT neutral is similarity-aligned to the MakeHuman neutral by the two heads'
   detected MediaPipe points, registered onto it with trimesh.registration.nricp_amberg (the
   points as landmark constraints), and every anchor is moved to the closest MakeHuman surface
   point (left property anchors: mirrors of the right ones).

--depths-only keeps the shipped templates and only re-derives each origin's depth_mm from the
current depth table (as step 1 does, at the template's own MediaPipe correspondences on the ICT
neutral; MakeHuman takes the ICT depths), e.g. after the depth table changed.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np
import trimesh

import usd_autorig  # noqa: F401
from usd_autorig.io.load import load
from usd_autorig.landmarks.stage import detect_landmarks
from usd_autorig.muscles import skull as S
from usd_autorig.muscles.properties import _DEFAULTS, _base
from usd_autorig.muscles.specs import EYE_MP, MOUTH_MP, MUSCLE_SPECS, mirror_name
from usd_autorig.training import dataset as D
from usd_autorig.training.makehuman import read_base_vertex
from usd_autorig.training.templates import _anchor_point, template_mediapipe

log = logging.getLogger("build_muscle_templates")

# default properties (docs/muscles.md): (omega deg, Rs/L, Rf/L, K/L) linear; (K/L, Lz/L, W mm, Lm/L) sheet
PROPS = _DEFAULTS
MIRROR = np.array([-1.0, 1.0, 1.0])


def _anchor(mesh, p):
    c, _d, t = trimesh.proximity.closest_point(mesh, np.asarray(p, dtype=np.float64)[None])
    b = trimesh.triangles.points_to_barycentric(mesh.triangles[t], c)[0]
    b = np.clip(b, 0, 1)
    b /= b.sum()
    return {"face": int(t[0]), "vertices": mesh.faces[t[0]].tolist(), "barycentric": [round(float(x), 6) for x in b]}, c[0]


def _patch(mesh, p, radius):
    sel = np.nonzero(np.linalg.norm(mesh.triangles_center - p, axis=1) < radius)[0]
    return mesh.faces[sel].tolist()


def symmetric(points):
    """Average each point with the mirror of its partner; partners by a global assignment
    (Hungarian, on distances to the mirrored points) so that no two points share one."""
    from scipy.optimize import linear_sum_assignment

    ok = np.all(np.isfinite(points), axis=1)
    ids = np.nonzero(ok)[0]
    p = points[ids]
    cost = np.linalg.norm(p[:, None, :] - (p * MIRROR)[None, :, :], axis=2)
    rows, cols = linear_sum_assignment(cost)
    out = points.copy()
    out[ids[rows]] = 0.5 * (p[rows] + p[cols] * MIRROR)
    mid = np.abs(out[ids, 0]) < 1e-3 * np.ptp(p[:, 0])
    out[ids[mid], 0] = 0.0
    return out


def ict_neutral(shared):
    model = np.load(Path(shared) / "data" / "heads" / "ict_facekit" / "ict_facekit_model.npz")
    return model["neutral"][:11248].astype(np.float64)


def detect_dense(vertices, faces, name):
    """478 points of our landmark stage on a bare mesh (wrapped in a one-mesh Head)."""
    from usd_autorig.head import Head, SourceMesh

    f = np.asarray(faces, dtype=np.int64)
    mesh = SourceMesh(name=name, points=vertices, face_vertex_counts=np.full(len(f), 3, np.int32),
                      face_vertex_indices=f.ravel().astype(np.int32), transform=np.eye(4), vertex_offset=0, face_offset=0)
    head = Head(path=name, format="obj", meshes=(mesh,), vertices=vertices, faces=f,
                face_mesh=np.zeros(len(f), np.int32), face_polygon=np.arange(len(f)), up_axis="Y")
    lm = detect_landmarks(head)
    return np.asarray(lm.dense, dtype=np.float64), lm.detector


def build_ict(V, F, units_per_mm=0.1):
    mesh = trimesh.Trimesh(V, F, process=False)
    dense, detector = detect_dense(V, F, "ict_facekit_neutral")
    missing = np.nonzero(~np.all(np.isfinite(dense), axis=1))[0]
    if len(missing):
        raise SystemExit(f"the landmark stage did not place MediaPipe points {missing.tolist()} on the ICT neutral")
    Q = symmetric(dense)
    notes = [
        "origins: skin anchor pushed inward along the local skin normal (normal_patch triangles) by depth_mm, "
        "the soft-tissue depth of usd_autorig.muscles.skull.DEPTH_TABLE interpolated at the anchor",
        "property_anchors: skin points whose distances to the muscle ends give its properties on any identity; "
        "placed on the neutral from the default properties of usd_autorig.muscles.specs (linear: start/falloff "
        "along the fibre, angle at the cone half-angle; sheet: zone_end, width_a/width_b across the insertion, "
        "margin past it); left ones mirror the right ones",
        "mediapipe478: where the detector put each of its 478 points on the neutral (symmetrised): "
        "a fixed correspondence table for tests and references, not a detector",
    ]
    out = {"format": "usd_autorig.muscle_template", "version": 1,
           "topology": {"name": "ict_facekit_head_skin", "n_vertices": int(len(V)), "n_faces": int(len(F)),
                        "triangulation": "fan triangulation of polygons 0:11144 of ict_facekit_model.npz quads "
                                         "(as in the sampled OBJs)"},
           "units_per_mm": units_per_mm,
           "source": f"{detector} on the ICT-FaceKit generic neutral head skin, made mirror-symmetric; "
                     "MediaPipe anchors of usd_autorig.muscles.specs.MUSCLE_SPECS (docs/muscles.md)",
           "notes": [
               *notes,
               "built by scripts/build_muscle_templates.py"],
           "muscles": [], "sphincters": {}}
    depth = {}
    for spec in MUSCLE_SPECS:
        depth[spec.name] = float(S.tissue_depths(Q[spec.mp_origin][None], Q, scale=units_per_mm)[0] / units_per_mm)
    for spec in MUSCLE_SPECS:  # symmetric depths
        if spec.side == "right":
            m = 0.5 * (depth[spec.name] + depth[mirror_name(spec.name)])
            depth[spec.name] = depth[mirror_name(spec.name)] = m
    keys_by_name = {}
    for spec in MUSCLE_SPECS:
        ai, pi = _anchor(mesh, Q[spec.mp_insertion])
        ao, po = _anchor(mesh, Q[spec.mp_origin])
        patch = _patch(mesh, po, 8.0 * units_per_mm)
        nf = np.asarray(patch)
        n = np.cross(V[nf[:, 1]] - V[nf[:, 0]], V[nf[:, 2]] - V[nf[:, 0]]).sum(axis=0)
        n /= np.linalg.norm(n)
        org = po - depth[spec.name] * units_per_mm * n
        L = np.linalg.norm(pi - org)
        u = (pi - org) / L
        pr = PROPS[_base(spec.name)]
        rec = {"name": spec.name, "kind": spec.kind, "side": spec.side, "action_units": list(spec.action_units),
               "mp_origin": spec.mp_origin, "mp_insertion": spec.mp_insertion, "insertion": ai,
               "origin": dict(ao, depth_mm=round(depth[spec.name], 3), normal_patch=patch), "property_anchors": {}}
        if spec.kind == "linear":
            om, rs, rf, k = pr
            across = np.cross(u, n)
            across /= np.linalg.norm(across)
            keys = {"start": org + rs * L * u, "falloff": org + rf * L * u,
                    "angle": org + L * (np.cos(np.radians(om)) * u + np.sin(np.radians(om)) * across)}
        else:
            k, lz, w, lm = pr
            d = -u
            wdir = np.cross(n, d)
            wdir /= np.linalg.norm(wdir)
            keys = {"zone_end": pi + lz * L * d, "width_a": pi + 0.5 * w * units_per_mm * wdir,
                    "width_b": pi - 0.5 * w * units_per_mm * wdir, "margin": pi - lm * L * d}
        if spec.side == "left":
            keys = {kk: p * MIRROR for kk, p in keys_by_name[mirror_name(spec.name)].items()}
            if "width_a" in keys:
                keys["width_a"], keys["width_b"] = keys["width_b"], keys["width_a"]
        keys_by_name[spec.name] = keys
        rec["contraction_limit"] = k
        rec["property_anchors"] = {kk: _anchor(mesh, p)[0] for kk, p in keys.items()}
        out["muscles"].append(rec)
    for name, ids in (("orb_oris", MOUTH_MP), ("orb_oculi_R", EYE_MP["R"]), ("orb_oculi_L", EYE_MP["L"])):
        out["sphincters"][name] = {"mediapipe": list(ids), "points": [_anchor(mesh, Q[i])[0] for i in ids]}
    out["mediapipe478"] = [_anchor(mesh, Q[i])[0] for i in range(478)]
    out["up"] = {"mediapipe": [152, 10], "points": [_anchor(mesh, Q[152])[0], _anchor(mesh, Q[10])[0]]}
    return out, Q


def build_makehuman(ict_template, V, F, Q, shared, units_per_mm=0.01):
    head = load(Path(shared) / "data" / "heads" / "makehuman" / "samples_public" / "mh_head_seed0000_neutral.obj")
    VM, FM = head.vertices, head.faces
    target = trimesh.Trimesh(VM, FM, process=False)
    hit, _detector = detect_dense(VM, FM, "makehuman_neutral")
    hit = symmetric(hit)
    ids = [i for i in range(468) if np.all(np.isfinite(Q[i])) and np.all(np.isfinite(hit[i]))]
    a, b = Q[ids], hit[ids]
    ma, mb = a.mean(0), b.mean(0)
    U, s, Vt = np.linalg.svd((b - mb).T @ (a - ma))
    R = U @ Vt
    scale = s.sum() / ((a - ma) ** 2).sum()
    source = trimesh.Trimesh((V - ma) @ R.T * scale + mb, F, process=False)
    ict_mesh = trimesh.Trimesh(V, F, process=False)
    front = [i for i in ids if Q[i, 2] > np.median(Q[ids, 2]) - 5.0]
    c, _d, t = trimesh.proximity.closest_point(ict_mesh, Q[front])
    bb = trimesh.triangles.points_to_barycentric(ict_mesh.triangles[t], c)
    t0 = time.perf_counter()
    reg = trimesh.registration.nricp_amberg(source, target, source_landmarks=(t, bb), target_positions=hit[front],
                                            steps=[[0.02, 10, 0.5, 10], [0.007, 5, 0.5, 10], [0.002, 2, 0.5, 10]],
                                            distance_threshold=0.3, use_faces=True)
    residual = float(np.linalg.norm(np.einsum("ij,ijk->ik", bb, reg[F[t]]) - hit[front], axis=1).mean())
    log.info("nricp_amberg %.1f s, landmark residual %.2f mm", time.perf_counter() - t0, residual / units_per_mm)

    def carry(anchor):
        p = _anchor_point(reg, anchor)
        return _anchor(target, p)

    import copy

    out = copy.deepcopy(ict_template)
    for rec in out["muscles"]:
        rec["insertion"], _ = carry(rec["insertion"])
        o, po = carry(rec["origin"])
        o.update(depth_mm=rec["origin"]["depth_mm"], normal_patch=_patch(target, po, 12 * units_per_mm))
        rec["origin"] = o
        rec["property_anchors"] = {k: carry(a)[0] for k, a in rec["property_anchors"].items()}
    # hm08 is mirror-symmetric: average each right anchor with the mirror of its left partner
    by = {r["name"]: r for r in out["muscles"]}
    for rec in out["muscles"]:
        if rec["side"] != "right":
            continue
        mate = by[mirror_name(rec["name"])]
        for key in ("insertion", "origin"):
            p = 0.5 * (_anchor_point(VM, rec[key]) + _anchor_point(VM, mate[key]) * MIRROR)
            for r, q in ((rec, p), (mate, p * MIRROR)):
                a, on_skin = _anchor(target, q)
                if key == "origin":
                    a.update(depth_mm=r["origin"]["depth_mm"], normal_patch=_patch(target, on_skin, 12 * units_per_mm))
                r[key] = a
        swap = {"width_a": "width_b", "width_b": "width_a"}  # the mirror swaps the two sides of a sheet zone
        for k, a in list(rec["property_anchors"].items()):
            partner = mate["property_anchors"][swap.get(k, k)]
            p = 0.5 * (_anchor_point(VM, a) + _anchor_point(VM, partner) * MIRROR)
            rec["property_anchors"][k] = _anchor(target, p)[0]
            mate["property_anchors"][swap.get(k, k)] = _anchor(target, p * MIRROR)[0]
    carried = symmetric(np.stack([carry(a)[1] for a in out["mediapipe478"]]))
    out["mediapipe478"] = [_anchor(target, p)[0] for p in carried]
    for sph in out["sphincters"].values():  # the same points as the (symmetrised) MediaPipe table
        sph["points"] = [_anchor(target, carried[i])[0] for i in sph["mediapipe"]]
    out["up"]["points"] = [_anchor(target, carried[i])[0] for i in out["up"]["mediapipe"]]
    out["units_per_mm"] = units_per_mm
    base_vertex = read_base_vertex(head.path)
    if base_vertex is None or len(base_vertex) != len(VM):
        raise SystemExit(f"{head.path}: no head_vertex_to_base_vertex mapping beside the MakeHuman neutral")
    out["topology"] = {"name": "makehuman_hm08_head", "n_vertices": int(len(VM)), "n_faces": int(len(FM)),
                       "triangulation": "fan triangulation of the polygons of the heads written by build_mh.py "
                                        "(hm08 head subset, fixed topology)",
                       "base_vertex": base_vertex.tolist(),
                       "base_mesh": "MakeHuman hm08 base mesh (base_hm08.obj, 19158 vertices); "
                                    "base_vertex[i] is the base vertex of template vertex i"}
    out["source"] = ("ICT-FaceKit template carried onto the MakeHuman neutral head "
                     "(samples_public/mh_head_seed0000_neutral): ICT "
                     "neutral similarity-aligned by the two heads' detected MediaPipe points, registered with "
                     "trimesh.registration.nricp_amberg (MediaPipe points as constraints; "
                     f"mean residual {residual / units_per_mm:.1f} mm), "
                     "every anchor moved to the closest MakeHuman surface point")
    out["notes"] = ict_template["notes"] + [
        "origin depth_mm kept from the ICT template; normal_patch: MakeHuman triangles within 12 mm"]
    return out


def origin_depths(V, template) -> dict:
    """depth_mm of each muscle origin: the depth table at its MediaPipe anchor, averaged over the mirror pair."""
    Q = template_mediapipe(V, template)
    scale = template["units_per_mm"]
    depth = {spec.name: float(S.tissue_depths(Q[spec.mp_origin][None], Q, scale=scale)[0] / scale) for spec in MUSCLE_SPECS}
    for spec in MUSCLE_SPECS:
        if spec.side == "right":
            depth[spec.name] = depth[mirror_name(spec.name)] = 0.5 * (depth[spec.name] + depth[mirror_name(spec.name)])
    return depth


def update_depths(V, out_dir) -> None:
    """Rewrite depth_mm in the templates of ``out_dir`` from the current depth table."""
    paths = [Path(out_dir, f"muscle_template_{name}.json") for name in ("ict", "makehuman")]
    templates = [json.loads(p.read_text()) for p in paths]
    depth = origin_depths(V, templates[0])
    for path, tmpl in zip(paths, templates):
        for rec in tmpl["muscles"]:
            old = rec["origin"]["depth_mm"]
            rec["origin"]["depth_mm"] = round(depth[rec["name"]], 3)
            log.info("%s %s: depth %.3f -> %.3f mm", path.name, rec["name"], old, rec["origin"]["depth_mm"])
        path.write_text(json.dumps(tmpl, indent=0, separators=(",", ":")))
        log.info("wrote %s", path)


def main(argv=None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shared", default=None)
    ap.add_argument("--out", default=str(Path(usd_autorig.__file__).parent / "_data"))
    ap.add_argument("--depths-only", action="store_true", help="only re-derive origin depths from the current depth table")
    a = ap.parse_args(argv)
    shared = D.shared_root(a.shared)
    V = ict_neutral(shared)
    if a.depths_only:
        update_depths(V, a.out)
        return 0
    model = np.load(shared / "data" / "heads" / "ict_facekit" / "ict_facekit_model.npz")
    tris = []
    for q in model["quads"][:11144]:
        tris.append(q[:3])
        if q[3] >= 0:
            tris.append(q[[0, 2, 3]])
    F = np.asarray(tris, dtype=np.int64)
    ict, Q = build_ict(V, F)
    mh = build_makehuman(ict, V, F, Q, shared)
    for name, tmpl in (("muscle_template_ict.json", ict), ("muscle_template_makehuman.json", mh)):
        Path(a.out, name).write_text(json.dumps(tmpl, indent=0, separators=(",", ":")))
        log.info("wrote %s", Path(a.out, name))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
