"""Run inside Blender's Python (the bpy venv): import a glb or USD file, turn one bone, dump the skinned points.

usage: python blender_pose_probe.py FILE OUT.json BONE DEGREES
Writes {"bones": [...], "objects": {name: {"rest": [[x, y, z], ...], "posed": [...]}}}: every mesh
object's evaluated points (armature deformation applied, world space) before and after turning
BONE by DEGREES about its own local X axis; the file's own animation is cleared first, so the
rest pose is the bind pose.
"""

import json
import math
import sys

import bpy

path, out, bone, degrees = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
bpy.ops.wm.read_factory_settings(use_empty=True)
if path.lower().endswith((".glb", ".gltf")):
    bpy.ops.import_scene.gltf(filepath=path)
else:
    bpy.ops.wm.usd_import(filepath=path)
scene = bpy.context.scene
arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
for obj in bpy.data.objects:
    if obj.animation_data is not None:
        obj.animation_data_clear()
    keys = obj.data.shape_keys if obj.type == "MESH" else None
    if keys is not None and keys.animation_data is not None:
        keys.animation_data_clear()
        for kb in keys.key_blocks:
            kb.value = 0.0
for pb in arm.pose.bones:
    pb.rotation_mode = "QUATERNION"
    pb.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
    pb.location = (0.0, 0.0, 0.0)


def points():
    bpy.context.view_layer.update()
    deps = bpy.context.evaluated_depsgraph_get()
    result = {}
    for obj in bpy.data.objects:
        if obj.type != "MESH" or obj.parent is None and not any(m.type == "ARMATURE" for m in obj.modifiers):
            continue  # the importer's bone display shapes
        ev = obj.evaluated_get(deps)
        mesh = ev.to_mesh()
        mw = ev.matrix_world
        result[obj.name] = [tuple(mw @ v.co) for v in mesh.vertices]
        ev.to_mesh_clear()
    return result


rest = points()
names = [b.name for b in arm.pose.bones]
target = next(b for b in arm.pose.bones if b.name == bone or b.name.endswith("/" + bone) or b.name.endswith(bone))
half = math.radians(degrees) / 2
target.rotation_quaternion = (math.cos(half), math.sin(half), 0.0, 0.0)
posed = points()
json.dump({"bones": names, "bone": target.name,
           "objects": {k: {"rest": rest[k], "posed": posed[k]} for k in rest}}, open(out, "w"))
