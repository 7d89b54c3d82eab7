"""
view
----

A self-contained HTML viewer of a rig's glb (three.js vendored in ``_three/``).
"""
