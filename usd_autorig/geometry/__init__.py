"""
geometry
--------

Geometry on arrays: surface queries (normals, closest points), polygons (fan triangulation,
normals over polygons), similarity alignment, fold tests and the working frame. numpy, scipy and
libigl only; nothing here knows about faces, muscles or files.
"""
