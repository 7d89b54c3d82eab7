"""
usd
---

Everything that reads or writes Autorig prims: schema registration, the output asset, and the
landmark, muscle, skull and expression prims (one rig writer, :mod:`~usd_autorig.usd.rig`).
"""
