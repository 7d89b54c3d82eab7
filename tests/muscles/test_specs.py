"""Tests of usd_autorig.muscles.specs: template, ground-truth placement, sphincters, properties."""

from __future__ import annotations

import numpy as np
import pytest

from usd_autorig.muscles import specs as A

ICT_SKIN = 11248


def _ict_model(shared_data):
    path = shared_data / "heads" / "ict_facekit" / "ict_facekit_model.npz"
    return np.load(path)


def _ict_faces(model):
    quads = model["quads"][:11144]
    tris = []
    for q in quads:
        tris.append(q[:3])
        if q[3] >= 0:
            tris.append(q[[0, 2, 3]])
    return np.asarray(tris, dtype=np.int64)


def test_muscle_set_is_23_plus_three_sphincters():
    assert len(A.MUSCLE_NAMES) == 23
    assert len(set(A.MUSCLE_NAMES)) == 23
    assert A.SPHINCTER_NAMES == ("orb_oris", "orb_oculi_R", "orb_oculi_L")
    for name in A.MUSCLE_NAMES:
        assert A.mirror_name(name) in A.MUSCLE_NAMES
    assert A.mirror_name("mentalis") == "mentalis"


def test_template_is_mirror_consistent_in_structure():
    t = A.load_template("ict")
    by_name = {m["name"]: m for m in t["muscles"]}
    assert [m["name"] for m in t["muscles"]] == list(A.MUSCLE_NAMES)
    for name, rec in by_name.items():
        mate = by_name[A.mirror_name(name)]
        assert rec["kind"] == mate["kind"]
        assert rec["origin"]["depth_mm"] == pytest.approx(mate["origin"]["depth_mm"])
        assert rec["origin"]["depth_mm"] > 2.0  # origins are pushed onto bone
        assert sorted(rec["property_anchors"]) == sorted(mate["property_anchors"])


def _mirror(p):
    return np.asarray(p) * np.array([-1.0, 1.0, 1.0])


def test_ict_neutral_muscles_are_mirror_symmetric(shared_data):
    model = _ict_model(shared_data)
    v = model["neutral"][:ICT_SKIN].astype(np.float64)  # the ICT neutral is symmetric about x = 0
    muscles = {m.name: m for m in A.ict_muscles(v)}
    assert set(muscles) == set(A.MUSCLE_NAMES) | set(A.SPHINCTER_NAMES)
    for name in A.MUSCLE_NAMES:
        m, mate = muscles[name], muscles[A.mirror_name(name)]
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
    m = {x.name: x for x in A.ict_muscles(v)}
    # subject's right is -x in the ICT frame
    for name in A.MUSCLE_NAMES:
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
    f = _ict_faces(model)
    mesh = trimesh.Trimesh(v, f, process=False)
    muscles = A.ict_muscles(v)[:23]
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


def test_orbicularis_oris_matches_equation_6():
    # a constructed mouth in a tilted plane
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    x, y = q[:, 0], q[:, 1]
    centre = np.array([1.0, 2.0, 3.0])
    a, b = 2.5, 1.0
    local = np.array([[-a, 0], [a, 0], [0, b], [0, -b], [-0.7, 0.9], [0.7, 0.9], [-0.7, -0.9], [0.7, -0.9]])
    mouth = centre + local[:, :1] * x + local[:, 1:] * y
    up = y + 0.3 * x  # not orthogonal on purpose
    m = A.orbicularis_oris(mouth, up)
    c = mouth.mean(axis=0)
    a_eq = 0.5 * (np.linalg.norm(c - mouth[0]) + np.linalg.norm(c - mouth[1]))
    b_eq = 0.5 * (np.linalg.norm(c - mouth[2]) + np.linalg.norm(c - mouth[3]))
    assert np.allclose(m.center, c)
    assert np.allclose(m.semi_axes, [a_eq, b_eq])
    assert np.allclose(m.major_axis, x)
    assert np.allclose(m.minor_axis, y)
    assert np.allclose(np.cross(m.major_axis, m.minor_axis), np.cross(x, y))
    assert np.allclose(m.origin, c - a_eq * x) and np.allclose(m.insertion, c + a_eq * x)
    assert m.kind == "sphincter" and m.depth == pytest.approx(b_eq)


def test_orbicularis_oculi_per_eye():
    up = np.array([0.0, 1.0, 0.0])
    right = np.array([[-4.4, 3.3, 8.7], [-1.8, 3.2, 9.2], [-3.2, 4.0, 9.6], [-3.2, 3.0, 9.5]])
    left = right * np.array([-1, 1, 1])
    r = A.orbicularis_oculi(right, up, "R")
    lt = A.orbicularis_oculi(left, up, "L")
    assert r.major_axis[0] > 0 and lt.major_axis[0] > 0  # both run toward the subject's left
    assert np.allclose(r.semi_axes, lt.semi_axes)
    x = (right[1] - right[0]) / np.linalg.norm(right[1] - right[0])
    y = up - x * (up @ x)
    y /= np.linalg.norm(y)
    assert np.allclose(r.major_axis, x) and np.allclose(r.minor_axis, y)
    assert r.semi_axes[0] == pytest.approx(0.5 * np.linalg.norm(right[0] - right[1]) * 1.6)
    assert r.semi_axes[1] == pytest.approx(0.5 * abs((right[2] - right[3]) @ y) * 2.2)
    # a lid landmark sunk behind the lid margin (an open socket) does not change the ellipse
    sunk = right.copy()
    sunk[2] = sunk[2] - 0.5 * np.cross(x, y)
    assert np.allclose(A.orbicularis_oculi(sunk, up, "R").semi_axes, r.semi_axes)
    with pytest.raises(ValueError):
        A.orbicularis_oculi(right, right[0] - right[1], "R")  # up parallel to the major axis


def test_template_rejects_wrong_vertex_count():
    with pytest.raises(ValueError, match="11248"):
        A.ict_muscles(np.zeros((100, 3)))


def _makehuman_neutral(shared_data):
    from usd_autorig.io.load import load

    path = shared_data / "heads" / "makehuman" / "samples_public" / "mh_head_seed0000_neutral.obj"
    return load(path), A.makehuman_base_vertex(path)


def _base_hm08_vertices(shared_data):
    path = shared_data / "heads" / "makehuman" / "base_hm08.obj"
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.asarray(rows, dtype=np.float64)


def test_makehuman_base_vertex_reads_the_sample_metadata(shared_data, tmp_path):
    head, base = _makehuman_neutral(shared_data)
    assert base.dtype == np.int64 and base.shape == (len(head.vertices),)
    assert np.array_equal(base, A.load_template("makehuman")["topology"]["base_vertex"])
    # the head's vertices are the base mesh's, moved by the neutral's macro targets only
    assert len(np.unique(base)) == len(base)
    assert A.makehuman_base_vertex(tmp_path / "no_metadata.obj") is None


def test_makehuman_muscles_follow_the_base_vertex_mapping(shared_data):
    """A head with the same base-mesh vertices in another order gets the same muscles."""
    head, base = _makehuman_neutral(shared_data)
    v, f = head.vertices, head.faces
    reference = A.makehuman_muscles(v)
    perm = np.random.default_rng(7).permutation(len(v))  # new vertex i is old vertex perm[i]
    inverse = np.argsort(perm)
    v2, f2, base2 = v[perm], inverse[f], base[perm]
    moved = A.makehuman_muscles(v2, base_vertex=base2, faces=f2)
    for a, b in zip(reference, moved):
        assert a.name == b.name
        assert np.allclose(a.origin, b.origin, atol=1e-9) and np.allclose(a.insertion, b.insertion, atol=1e-9)
        if a.kind != "sphincter":
            assert b.insertion_face >= 0
            tri = v2[f2[b.insertion_face]]
            assert np.allclose(b.insertion_barycentric @ tri, b.insertion, atol=1e-9)
    # another cut (here: more vertices) without its mapping is refused instead of silently misplaced
    with pytest.raises(ValueError, match="base_vertex"):
        A.makehuman_muscles(np.vstack([v, v[:5]]))


def test_makehuman_muscles_on_the_full_base_mesh(shared_data):
    """The hm08 base mesh itself (19158 vertices, identity mapping) gets the muscles of its head cut."""
    _head, base = _makehuman_neutral(shared_data)
    full = _base_hm08_vertices(shared_data)
    with pytest.raises(ValueError, match="base_vertex"):
        A.makehuman_muscles(full)  # formerly accepted silently, reading the wrong vertices
    on_full = A.makehuman_muscles(full, base_vertex=np.arange(len(full)))
    on_cut = A.makehuman_muscles(full[base])
    for a, b in zip(on_cut, on_full):
        assert np.allclose(a.origin, b.origin, atol=1e-9) and np.allclose(a.insertion, b.insertion, atol=1e-9)
        assert b.insertion_face == -1 or a.kind == "sphincter"  # no faces given: anchors kept, faces unknown
    # left/right muscles are mirror images on the symmetric base mesh (x -> -x)
    by = {m.name: m for m in on_full}
    for name in A.MUSCLE_NAMES:
        if name.endswith("_R"):
            mate = by[A.mirror_name(name)]
            assert np.allclose(by[name].insertion, mate.insertion * [-1, 1, 1], atol=2e-3)  # 0.2 mm in dm


def test_makehuman_mapping_errors(shared_data):
    _head, base = _makehuman_neutral(shared_data)
    full = _base_hm08_vertices(shared_data)
    with pytest.raises(ValueError, match="same base-mesh vertex"):
        A.makehuman_muscles(full[base], base_vertex=np.r_[base[:-1], base[0]])
    rec = A.load_template("makehuman")["muscles"][0]["insertion"]["vertices"]
    keep = np.setdiff1d(np.arange(len(base)), rec)
    with pytest.raises(ValueError, match="lacks"):
        A.makehuman_muscles(full[base[keep]], base_vertex=base[keep])
