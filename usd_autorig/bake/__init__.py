"""
bake
----

Stage 4, interchange: blendshape deltas, the emotion clip, UsdSkel and glTF baking, and
validation of what was written.
"""
