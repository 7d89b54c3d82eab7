"""Tests of usd_autorig.training.templates and .makehuman: the ground-truth muscle templates placed on ICT and MakeHuman heads."""

from __future__ import annotations

import numpy as np
import pytest

from meshes import ict_skin_faces
from usd_autorig.muscles.specs import MUSCLE_NAMES, SPHINCTER_NAMES, mirror_name
from usd_autorig.training.makehuman import makehuman_muscles, read_base_vertex
from usd_autorig.training.templates import ict_muscles, load_template

ICT_SKIN = 11248


def _ict_model(shared_data):
    path = shared_data / "heads" / "ict_facekit" / "ict_facekit_model.npz"
    return np.load(path)


def test_template_is_mirror_consistent_in_structure():
    t = load_template("ict")
    by_name = {m["name"]: m for m in t["muscles"]}
    assert [m["name"] for m in t["muscles"]] == list(MUSCLE_NAMES)
    for name, rec in by_name.items():
        mate = by_name[mirror_name(name)]
        assert rec["kind"] == mate["kind"]
        assert rec["origin"]["depth_mm"] == pytest.approx(mate["origin"]["depth_mm"])
        assert rec["origin"]["depth_mm"] > 2.0  # origins are pushed onto bone
        assert sorted(rec["property_anchors"]) == sorted(mate["property_anchors"])


def _mirror(p):
    return np.asarray(p) * np.array([-1.0, 1.0, 1.0])


def test_ict_neutral_muscles_are_mirror_symmetric(shared_data):
    model = _ict_model(shared_data)
    v = model["neutral"][:ICT_SKIN].astype(np.float64)  # the ICT neutral is symmetric about x = 0
    muscles = {m.name: m for m in ict_muscles(v)}
    assert set(muscles) == set(MUSCLE_NAMES) | set(SPHINCTER_NAMES)
    for name in MUSCLE_NAMES:
        m, mate = muscles[name], muscles[mirror_name(name)]
        assert np.linalg.norm(m.origin - _mirror(mate.origin)) < 0.1  # 1 mm in cm units
        assert np.linalg.norm(m.insertion - _mirror(mate.insertion)) < 0.1
        assert m.length == pytest.approx(mate.length, rel=0.03)
        if m.kind == "linear":
            assert m.influence_angle == pytest.approx(mate.influence_angle, abs=2.0)
            assert 0 < m.start_radius < m.falloff_radius
        else:
            assert m.zone_width > 0 and m.zone_length > 0
    r, lt = muscles["orb_oculi_R"], muscles["orb_oculi_L"]
    assert np.linalg.norm(r.center - _mirror(lt.center)) < 0.1
    assert np.allclose(r.semi_axes, lt.semi_axes, atol=0.05)


def test_ict_muscles_anatomical_layout(shared_data):
    model = _ict_model(shared_data)
    v = model["neutral"][:ICT_SKIN].astype(np.float64)
    m = {x.name: x for x in ict_muscles(v)}
    # subject's right is -x in the ICT frame
    for name in MUSCLE_NAMES:
        if name.endswith("_R"):
            assert m[name].insertion[0] < 0
    assert m["frontalis_med_R"].origin[1] > m["frontalis_med_R"].insertion[1]  # fibres run up to the hairline
    assert m["zyg_major_R"].origin[0] < m["zyg_major_R"].insertion[0]  # from the cheekbone toward the mouth
    assert m["zyg_major_R"].origin[1] > m["zyg_major_R"].insertion[1]
    assert m["dao_R"].origin[1] < m["dao_R"].insertion[1]  # pulls the corner down
    oris = m["orb_oris"]
    assert oris.semi_axes[0] > oris.semi_axes[1] > 0


def test_ict_origins_below_skin_and_insertions_on_skin(shared_data):
    import trimesh

    model = _ict_model(shared_data)
    rng = np.random.default_rng(3)
    w = rng.standard_normal(len(model["identity_names"])).astype(np.float32)
    v = (model["neutral"] + np.tensordot(w, model["identity_modes"], 1))[:ICT_SKIN].astype(np.float64)
    f = ict_skin_faces(model)
    mesh = trimesh.Trimesh(v, f, process=False)
    muscles = ict_muscles(v)[:23]
    ins = np.stack([m.insertion for m in muscles])
    _c, d_ins, tri = trimesh.proximity.closest_point(mesh, ins)
    assert d_ins.max() < 1e-6
    # insertion anchor indexes the same fan triangulation
    for m in muscles:
        p = m.insertion_barycentric @ v[f[m.insertion_face]]
        assert np.allclose(p, m.insertion, atol=1e-9)
    org = np.stack([m.origin for m in muscles])
    _c, d_org, _t = trimesh.proximity.closest_point(mesh, org)
    assert d_org.min() > 0.2  # at least 2 mm of tissue above every origin
    assert d_org.max() < 2.5


def test_template_rejects_wrong_vertex_count():
    with pytest.raises(ValueError, match="11248"):
        ict_muscles(np.zeros((100, 3)))


def _makehuman_neutral(shared_data):
    from usd_autorig.io.load import load

    path = shared_data / "heads" / "makehuman" / "samples_public" / "mh_head_seed0000_neutral.obj"
    return load(path), read_base_vertex(path)


def _base_hm08_vertices(shared_data):
    path = shared_data / "heads" / "makehuman" / "base_hm08.obj"
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.asarray(rows, dtype=np.float64)


def test_makehuman_base_vertex_reads_the_sample_metadata(shared_data, tmp_path):
    head, base = _makehuman_neutral(shared_data)
    assert base.dtype == np.int64 and base.shape == (len(head.vertices),)
    assert np.array_equal(base, load_template("makehuman")["topology"]["base_vertex"])
    # the head's vertices are the base mesh's, moved by the neutral's macro targets only
    assert len(np.unique(base)) == len(base)
    assert read_base_vertex(tmp_path / "no_metadata.obj") is None


def test_makehuman_muscles_follow_the_base_vertex_mapping(shared_data):
    """A head with the same base-mesh vertices in another order gets the same muscles."""
    head, base = _makehuman_neutral(shared_data)
    v, f = head.vertices, head.faces
    reference = makehuman_muscles(v)
    perm = np.random.default_rng(7).permutation(len(v))  # new vertex i is old vertex perm[i]
    inverse = np.argsort(perm)
    v2, f2, base2 = v[perm], inverse[f], base[perm]
    moved = makehuman_muscles(v2, base_vertex=base2, faces=f2)
    for a, b in zip(reference, moved):
        assert a.name == b.name
        assert np.allclose(a.origin, b.origin, atol=1e-9) and np.allclose(a.insertion, b.insertion, atol=1e-9)
        if a.kind != "sphincter":
            assert b.insertion_face >= 0
            tri = v2[f2[b.insertion_face]]
            assert np.allclose(b.insertion_barycentric @ tri, b.insertion, atol=1e-9)
    # another cut (here: more vertices) without its mapping is refused instead of silently misplaced
    with pytest.raises(ValueError, match="base_vertex"):
        makehuman_muscles(np.vstack([v, v[:5]]))


def test_makehuman_muscles_on_the_full_base_mesh(shared_data):
    """The hm08 base mesh itself (19158 vertices, identity mapping) gets the muscles of its head cut."""
    _head, base = _makehuman_neutral(shared_data)
    full = _base_hm08_vertices(shared_data)
    with pytest.raises(ValueError, match="base_vertex"):
        makehuman_muscles(full)  # formerly accepted silently, reading the wrong vertices
    on_full = makehuman_muscles(full, base_vertex=np.arange(len(full)))
    on_cut = makehuman_muscles(full[base])
    for a, b in zip(on_cut, on_full):
        assert np.allclose(a.origin, b.origin, atol=1e-9) and np.allclose(a.insertion, b.insertion, atol=1e-9)
        assert b.insertion_face == -1 or a.kind == "sphincter"  # no faces given: anchors kept, faces unknown
    # left/right muscles are mirror images on the symmetric base mesh (x -> -x)
    by = {m.name: m for m in on_full}
    for name in MUSCLE_NAMES:
        if name.endswith("_R"):
            mate = by[mirror_name(name)]
            assert np.allclose(by[name].insertion, mate.insertion * [-1, 1, 1], atol=2e-3)  # 0.2 mm in dm


def test_makehuman_mapping_errors(shared_data):
    _head, base = _makehuman_neutral(shared_data)
    full = _base_hm08_vertices(shared_data)
    with pytest.raises(ValueError, match="same base-mesh vertex"):
        makehuman_muscles(full[base], base_vertex=np.r_[base[:-1], base[0]])
    rec = load_template("makehuman")["muscles"][0]["insertion"]["vertices"]
    keep = np.setdiff1d(np.arange(len(base)), rec)
    with pytest.raises(ValueError, match="lacks"):
        makehuman_muscles(full[base[keep]], base_vertex=base[keep])
