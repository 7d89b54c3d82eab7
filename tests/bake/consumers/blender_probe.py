"""Run inside Blender's Python (the bpy venv): import a glb or USD file, dump shape keys as JSON.

usage: python blender_probe.py FILE OUT.json
"""

import json
import sys

import bpy

path, out = sys.argv[1], sys.argv[2]
bpy.ops.wm.read_factory_settings(use_empty=True)
if path.lower().endswith((".glb", ".gltf")):
    bpy.ops.import_scene.gltf(filepath=path)
else:
    bpy.ops.wm.usd_import(filepath=path)

result = {"objects": {}, "actions": [a.name for a in bpy.data.actions]}
for obj in bpy.data.objects:
    if obj.type != "MESH":
        continue
    keys = obj.data.shape_keys
    entry = {"n_vertices": len(obj.data.vertices), "keys": {}, "animated": False}
    if keys is not None:
        basis = keys.reference_key
        base = [tuple(p.co) for p in basis.data]
        entry["basis"] = base
        for kb in keys.key_blocks:
            if kb == basis:
                continue
            entry["keys"][kb.name] = [tuple(p.co) for p in kb.data]
        ad = keys.animation_data
        entry["animated"] = bool(ad is not None and ad.action is not None)
    result["objects"][obj.name] = entry
with open(out, "w") as f:
    json.dump(result, f)
