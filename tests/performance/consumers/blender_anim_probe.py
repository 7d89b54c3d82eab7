"""Run inside Blender's Python (the bpy venv): import a glb, play each action on the shape keys, dump values.

usage: python blender_anim_probe.py FILE.glb OUT.json

For every action the import made: its frame range, and the value of every shape key at each whole frame
of that range with the action assigned to the mesh's shape keys.
"""

import json
import sys

import bpy

path, out = sys.argv[1], sys.argv[2]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
scene = bpy.context.scene
result = {"actions": {}, "fps": scene.render.fps / scene.render.fps_base}
meshes = [o for o in bpy.data.objects if o.type == "MESH" and o.data.shape_keys is not None]
for action in bpy.data.actions:
    start, end = (int(round(v)) for v in action.frame_range)
    entry = {"frame_range": [start, end], "values": {}}
    for obj in meshes:
        keys = obj.data.shape_keys
        if keys.animation_data is None:
            keys.animation_data_create()
        ad = keys.animation_data
        ad.action = action
        slots = getattr(action, "slots", None)
        if slots:
            ad.action_slot = slots[0]
        for frame in range(start, end + 1):
            scene.frame_set(frame)
            for kb in keys.key_blocks[1:]:
                entry["values"].setdefault(kb.name, []).append(float(kb.value))
        break
    result["actions"][action.name] = entry
with open(out, "w") as f:
    json.dump(result, f)
