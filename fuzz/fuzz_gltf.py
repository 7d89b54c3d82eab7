"""fuzz_gltf.py: the glTF reader (JSON with an embedded base64 buffer) under atheris."""

import base64
import json
import struct

import harness


def seeds() -> dict[str, bytes]:
    points = struct.pack("<12f", 0, 0, 0, 1, 0, 0, 1, 1, 0.2, 0, 1, 0.1)
    indices = struct.pack("<6H", 0, 1, 2, 0, 2, 3)
    blob = points + indices
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "translation": [0, 0, 1]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                        {"buffer": 0, "byteOffset": 48, "byteLength": 12}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 0.2]},
                      {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}],
    }
    return {"quad.gltf": json.dumps(doc).encode()}


if __name__ == "__main__":
    harness.run(".gltf", seeds)
