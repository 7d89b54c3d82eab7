"""Tests of usd_autorig.training.dataset and usd_autorig.usd.muscles: dataset format, builders, bad datasets."""

from __future__ import annotations

import numpy as np
import pytest

import usd_autorig  # noqa: F401  (schema first)
from usd_autorig.landmarks.result import Landmarks
from usd_autorig.muscles.model import Muscle, Skull
from usd_autorig.muscles.specs import MUSCLE_NAMES, MUSCLE_SPECS
from usd_autorig.muscles.sphincters import orbicularis_oris
from usd_autorig.training import dataset as D
from usd_autorig.training.makehuman import makehuman_muscles, read_base_vertex
from usd_autorig.training.templates import ict_muscles
from usd_autorig.usd import schema
from usd_autorig.usd.landmarks import author_landmark_set
from usd_autorig.usd.muscles import author_muscles, author_skull, read_muscles, read_skull


def _muscles(rng, names=MUSCLE_NAMES):
    out = []
    for spec_name in names:
        spec = next(s for s in MUSCLE_SPECS if s.name == spec_name)
        o, i = rng.normal(size=3), rng.normal(size=3)
        kw = dict(influence_angle=30.0, start_radius=0.9, falloff_radius=1.4) if spec.kind == "linear" else \
            dict(zone_length=1.0, zone_width=0.5, zone_margin=0.2)
        out.append(Muscle(spec.name, spec.kind, spec.side, spec.action_units, o, i, insertion_face=3,
                          insertion_barycentric=np.array([0.2, 0.3, 0.5]), **kw))
    mouth = np.array([[-2.5, 0, 0], [2.5, 0, 0], [0, 1, 0], [0, -1, 0], [-1, 1, 0], [1, 1, 0], [-1, -1, 0], [1, -1, 0.0]])
    out.append(orbicularis_oris(mouth, [0, 1, 0]))
    return out


def _write_rig(path, muscles, *, landmarks=True, n_landmarks=37, rng=None):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    root = UsdGeom.Xform.Define(stage, "/H")
    stage.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/H/Geom/skin")
    mesh.GetPointsAttr().Set([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    mesh.GetFaceVertexCountsAttr().Set([3])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2])
    prim = mesh.GetPrim()
    prim.ApplyAPI(schema.RIG_API)
    prim.GetRelationship("autorig:skin").SetTargets([prim.GetPath()])
    lm_paths = []
    if landmarks:
        pts = (rng or np.random.default_rng(0)).normal(size=(n_landmarks, 3))
        lm_paths.append(author_landmark_set(stage, "/H/Rig/Landmarks37", "gao37", [f"L{i}" for i in range(n_landmarks)],
                                            pts, np.eye(4)))
    paths = author_muscles(stage, "/H/Rig/Muscles", muscles, np.eye(4))
    prim.GetRelationship("autorig:landmarks").SetTargets(lm_paths)
    prim.GetRelationship("autorig:muscles").SetTargets(paths)
    stage.GetRootLayer().Save()


def test_author_and_read_muscles_round_trip_with_transform(tmp_path, rng):
    from pxr import Usd

    muscles = _muscles(rng)
    # file -> local: scale 2, rotate about z, translate
    c, s = np.cos(0.3), np.sin(0.3)
    f2l = np.eye(4)
    f2l[:3, :3] = 2.0 * np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    f2l[:3, 3] = [1, 2, 3]
    stage = Usd.Stage.CreateInMemory()
    paths = author_muscles(stage, "/Rig/Muscles", muscles, f2l)
    assert len(paths) == len(muscles)
    types = {stage.GetPrimAtPath(p).GetTypeName() for p in paths}
    assert types == {schema.LINEAR_MUSCLE, schema.SHEET_MUSCLE, schema.SPHINCTER_MUSCLE}
    for p in paths:
        prim = stage.GetPrimAtPath(p)
        assert prim.IsA(Usd.Typed)
        assert prim.GetAttribute("origin").GetTypeName() == "point3f"
        assert prim.GetAttribute("insertion").GetTypeName() == "point3f"
    back = read_muscles(stage.GetPrimAtPath("/Rig"), local_to_file=np.linalg.inv(f2l))
    assert [m.name for m in back] == [m.name for m in muscles]
    for a, b in zip(muscles, back):
        assert a.kind == b.kind and a.side == b.side and a.action_units == b.action_units
        assert np.allclose(a.origin, b.origin, atol=1e-5) and np.allclose(a.insertion, b.insertion, atol=1e-5)
        assert b.insertion_face == a.insertion_face
        if a.kind == "linear":
            assert b.falloff_radius == pytest.approx(a.falloff_radius, rel=1e-5)
            assert b.influence_angle == pytest.approx(a.influence_angle)
        elif a.kind == "sheet":
            assert b.zone_width == pytest.approx(a.zone_width, rel=1e-5)
        else:
            assert np.allclose(b.center, a.center, atol=1e-5)
            assert np.allclose(b.major_axis, a.major_axis, atol=1e-5)
            assert np.allclose(b.semi_axes, a.semi_axes, rtol=1e-5)
    # in local space the lengths are doubled
    local = read_muscles(stage.GetPrimAtPath("/Rig"))
    assert local[0].length == pytest.approx(2 * muscles[0].length, rel=1e-5)


def test_skull_prim_round_trip():
    from pxr import Usd

    skull = Skull(vertices=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), faces=np.array([[0, 1, 2]]),
                  tissue_depth=np.array([0.5, 0.6, 0.7]), skin_vertex=np.array([4, 5, 6]), source="table")
    stage = Usd.Stage.CreateInMemory()
    path = author_skull(stage, "/Rig/Skull", skull, np.eye(4))
    prim = stage.GetPrimAtPath(path)
    assert prim.GetTypeName() == schema.SKULL and prim.GetAttribute("purpose").Get() == "guide"
    back = read_skull(prim)
    assert np.allclose(back.vertices, skull.vertices) and np.array_equal(back.faces, skull.faces)
    assert np.allclose(back.tissue_depth, skull.tissue_depth) and np.array_equal(back.skin_vertex, skull.skin_vertex)


def test_read_dataset_arrays(tmp_path, rng):
    for k in range(3):
        _write_rig(tmp_path / f"h{k}.usda", _muscles(rng), rng=rng)
    d = D.read_dataset(tmp_path)
    assert d.landmarks.shape == (3, 37, 3)
    assert d.endpoints.shape == (3, 23, 2, 3)
    assert d.muscle_names == MUSCLE_NAMES
    assert d.properties["falloff_radius"].shape == (3, 23)
    lin = [i for i, n in enumerate(MUSCLE_NAMES) if MUSCLE_SPECS[i].kind == "linear"]
    assert np.all(np.isfinite(d.properties["falloff_radius"][:, lin]))
    assert np.isnan(d.properties["falloff_radius"][:, 0]).all()  # frontalis is a sheet
    assert set(d.sphincters) == {"orb_oris"} and d.sphincters["orb_oris"].shape == (3, 2)
    assert d.dense is None
    assert [h["name"] for h in d.heads] == ["h0", "h1", "h2"]


def test_bad_datasets_get_clear_errors(tmp_path, rng):
    with pytest.raises(D.DatasetError, match="not a folder"):
        D.read_dataset(tmp_path / "nope")
    few = tmp_path / "few"
    few.mkdir()
    _write_rig(few / "a.usda", _muscles(rng))
    with pytest.raises(D.DatasetError, match="at least 3"):
        D.read_dataset(few)

    missing = tmp_path / "missing"
    missing.mkdir()
    for k in range(2):
        _write_rig(missing / f"h{k}.usda", _muscles(rng))
    _write_rig(missing / "h2.usda", _muscles(rng, MUSCLE_NAMES[:-2]))
    with pytest.raises(D.DatasetError, match=r"h2.usda: missing muscles dli_L, mentalis"):
        D.read_dataset(missing)

    inconsistent = tmp_path / "inconsistent"
    inconsistent.mkdir()
    for k in range(2):
        _write_rig(inconsistent / f"h{k}.usda", _muscles(rng))
    _write_rig(inconsistent / "h2.usda", _muscles(rng)[:-1])  # no orbicularis oris
    with pytest.raises(D.DatasetError, match="h2.usda: muscle set differs"):
        D.read_dataset(inconsistent)

    nolm = tmp_path / "nolm"
    nolm.mkdir()
    for k in range(3):
        _write_rig(nolm / f"h{k}.usda", _muscles(rng), landmarks=(k != 1))
    with pytest.raises(D.DatasetError, match="h1.usda: no gao37"):
        D.read_dataset(nolm)

    wrong = tmp_path / "wrong"
    wrong.mkdir()
    for k in range(3):
        _write_rig(wrong / f"h{k}.usda", _muscles(rng), n_landmarks=36 if k == 2 else 37)
    with pytest.raises(D.DatasetError, match="36 points, expected 37"):
        D.read_dataset(wrong)

    norig = tmp_path / "norig"
    norig.mkdir()
    for k in range(3):
        (norig / f"h{k}.usda").write_text("#usda 1.0\ndef Xform \"X\" {}\n")
    with pytest.raises(D.DatasetError, match="no prim with AutorigRigAPI"):
        D.read_dataset(norig)


def _fake_detect(calls):
    def detect(head):
        calls.append(head.path)
        v = head.vertices
        return Landmarks(path=head.path, names=tuple(f"L{i:02d}" for i in range(37)),
                         points=v[np.linspace(0, len(v) - 1, 37).astype(int)],
                         dense=v[np.linspace(0, len(v) - 1, 478).astype(int)], detector="test double")
    return detect


@pytest.mark.slow
def test_build_ict_dataset_writes_ground_truth(tmp_path, shared_data):
    from usd_autorig.io.load import load

    calls = []
    meta = D.build_dataset("ict", range(5, 8), tmp_path / "ds", shared=shared_data.parent, detect=_fake_detect(calls))
    assert len(calls) == 3 and sorted(meta["heads"]) == ["ict_0005.usda", "ict_0006.usda", "ict_0007.usda"]
    d = D.read_dataset(tmp_path / "ds")
    assert [h["seed"] for h in d.heads] == [5, 6, 7] and {h["source"] for h in d.heads} == {"ict"}
    assert d.dense.shape == (3, 478, 3)
    # the endpoints are the template's muscles on the generated identity
    import subprocess
    import sys
    subprocess.run([sys.executable, str(shared_data.parent / "tools" / "sample_ict.py"), str(tmp_path / "raw"), "6", "1"],
                   check=True,
                   capture_output=True)
    head = load(tmp_path / "raw" / "ict_id_seed0006.obj")
    truth = ict_muscles(head.vertices)[:23]
    assert np.allclose(d.endpoints[1, :, 0], [m.origin for m in truth], atol=1e-4)
    assert np.allclose(d.endpoints[1, :, 1], [m.insertion for m in truth], atol=1e-4)
    # the second build reuses the landmark cache
    D.build_dataset("ict", range(5, 8), tmp_path / "ds", shared=shared_data.parent, detect=_fake_detect(calls))
    assert len(calls) == 3


def test_build_dataset_rejects_bad_arguments(tmp_path):
    with pytest.raises(usd_autorig.InputError, match="unknown dataset source"):
        D.build_dataset("lee", range(0, 2), tmp_path)
    with pytest.raises(usd_autorig.InputError, match="empty seed range"):
        D.build_dataset("ict", range(3, 3), tmp_path)


def test_makehuman_dataset_uses_the_base_vertex_mapping(tmp_path, shared_data, monkeypatch):
    """A MakeHuman head written in another vertex order (with its mapping beside it) gets the
    muscles of the template at the same places as the head in build_mh.py's order."""
    import json

    from usd_autorig.io.load import load

    src = shared_data / "heads" / "makehuman" / "samples_public" / "mh_head_seed0000_neutral.obj"
    head = load(src)
    base = read_base_vertex(src)
    perm = np.random.default_rng(3).permutation(len(head.vertices))
    inverse = np.argsort(perm)

    def generate(source, shared, seeds, work):
        assert source == "makehuman"
        obj = work / "mh_head_seed0000.obj"
        lines = ["v {:.6f} {:.6f} {:.6f}".format(*p) for p in head.vertices[perm]]
        lines += ["f {} {} {}".format(*(t + 1)) for t in inverse[head.faces]]
        obj.write_text("\n".join(lines) + "\n")
        (work / "mh_head_seed0000.json").write_text(json.dumps({"head_vertex_to_base_vertex": base[perm].tolist()}))
        return [(0, obj)]

    monkeypatch.setattr(D, "_generate", generate)
    D.build_dataset("makehuman", range(0, 1), tmp_path / "ds", shared=shared_data.parent, detect=_fake_detect([]))
    d = D.read_dataset(tmp_path / "ds", min_heads=1)
    truth = makehuman_muscles(head.vertices)[:23]  # the shipped head order needs no mapping
    # the dataset stores the skin mesh's local space: same as file space for these heads (identity transform)
    assert np.allclose(d.endpoints[0, :, 0], [m.origin for m in truth], atol=1e-5)
    assert np.allclose(d.endpoints[0, :, 1], [m.insertion for m in truth], atol=1e-5)
