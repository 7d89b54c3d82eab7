"""What the fuzzers (fuzz/) found, each kept as a small input: every one is now a clean refusal
(``InputError`` made by the reader, not the loader's catch-all) or a load with a warning."""

from __future__ import annotations

import json

import pytest

from usd_autorig.errors import InputError
from usd_autorig.io.load import load

TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0.1\nf 1 2 3\nf 2 4 3\n"

_USDA = """#usda 1.0
(
    defaultPrim = "Head"
)
def Xform "Head"
{{
    def Mesh "skin"
    {{
        int[] faceVertexCounts = [4, 3]
        int[] faceVertexIndices = [{indices}]
        {points_type}[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0.2), (0, 1, 0.1)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0){st}] (interpolation = "vertex")
    }}
}}
"""


def _refused(path, match):
    with pytest.raises(InputError, match=match) as info:
        load(path)
    assert info.value.__cause__ is None  # the reader's own verdict, not the catch-all's


def test_obj_face_index_past_int64(tmp_path):
    (tmp_path / "big.obj").write_text(TRI + "f 1 2 99999999999999999999\n")
    _refused(tmp_path / "big.obj", "too large")


def test_obj_material_library_name_too_long(tmp_path):
    (tmp_path / "long.obj").write_text("mtllib " + "x" * 5000 + "\n" + TRI)
    head = load(tmp_path / "long.obj")
    assert any("cannot be resolved" in w for w in head.warnings)


def test_ply_value_out_of_its_type_range(tmp_path):
    (tmp_path / "range.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0 300\n1 0 0 1\n0 1 0 1\n3 0 1 2\n")
    _refused(tmp_path / "range.ply", "malformed PLY")


def test_usd_points_of_an_unknown_type(tmp_path):
    (tmp_path / "t.usda").write_text(_USDA.format(indices="0, 1, 2, 3, 0, 2, 3", points_type="poinft3", st=", (1, 1), (0, 1)"))
    _refused(tmp_path / "t.usda", "arrays of numbers")


def test_usd_per_point_st_shorter_than_the_points(tmp_path):
    (tmp_path / "st.usda").write_text(_USDA.format(indices="0, 1, 2, 3, 0, 2, 3", points_type="point3f", st=""))
    head = load(tmp_path / "st.usda")
    assert head.meshes[0].uv is None and any("per-point st" in w for w in head.warnings)


def _gltf(tmp_path, doc):
    (tmp_path / "g.gltf").write_text(json.dumps(doc))
    return tmp_path / "g.gltf"


def test_gltf_version_1_and_a_malformed_data_uri_and_trimesh_assertions(tmp_path):
    _refused(_gltf(tmp_path, {"asset": {"version": "1.0"}}), "malformed glTF")
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
           "buffers": [{"byteLength": 36, "uri": "data:an/octet-stream;base64," + "A" * 48}],
           "bufferViews": [{"buffer": 0, "byteLength": 36}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}]}
    _refused(_gltf(tmp_path, doc), "malformed glTF|coincide")
    broken = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"translatimitves": []}],
              "buffers": [{"byteLength": 4, "uri": "data:application/octet-stream;base64,AAAAAA=="}],
              "bufferViews": [{"buffer": 0, "byteLength": 4}],
              "accessors": [{"bufferVie": 0, "componentType": 5123, "count": 2, "type": "SCALAR"}]}
    _refused(_gltf(tmp_path, broken), "malformed glTF|no triangle mesh")


def test_gltf_positions_that_are_not_3d(tmp_path):
    import base64
    import struct

    blob = struct.pack("<8f", 0, 0, 1, 0, 1, 1, 0, 1) + struct.pack("<6H", 0, 1, 2, 0, 2, 3)
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
           "buffers": [{"byteLength": len(blob),
                        "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
           "bufferViews": [{"buffer": 0, "byteLength": 32}, {"buffer": 0, "byteOffset": 32, "byteLength": 12}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC2"},
                         {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}]}
    _refused(_gltf(tmp_path, doc), "not 3D positions|malformed glTF")


def test_gltf_that_trips_trimesh(tmp_path):
    """The fuzzer's input as found (accessor and view keys misspelt): trimesh raises UnboundLocalError."""
    (tmp_path / "g.gltf").write_text(_TRIPS_TRIMESH)
    _refused(tmp_path / "g.gltf", "malformed glTF")


_TRIPS_TRIMESH = (
    '{"ascene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesb": 0, "translation": [0, 0, 1]}]'
    ', "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 0}]}], "buffers": '
    '[{"byteLength": 60, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwCAA'
    'AAAAAAAAACAPwAAgD/NzEw+AAAAAAAAgD/NzMw9AAABAAIAAAACAAMA"}], "bufferViess": [{"buffer": 0, '
    '"byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOfjset": 48, "byteLength": 12}], "a'
    'ccessors": [{"bufferVidw": 0, "componentType": 5126, "counmponentType": 5123,"count": 6, "'
    'type": "SCALAR"}]}'
)
