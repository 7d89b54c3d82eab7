"""
usd.py
------

USD / USDA / USDC / USDZ reader: every visible, non-guide Mesh under the default prim with its
world transform, ``primvars:st``, ``displayColor``, normals, the UsdPreviewSurface diffuse
texture, ``metersPerUnit`` and ``upAxis``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usd_autorig.errors import InputError, excerpt
from usd_autorig.io.confine import Confinement
from usd_autorig.io.source import RawMesh, ReadContext, read_image

__all__ = ["open_confined", "read"]


def open_confined(path: Path, confine: Confinement):
    """Open the input's stage composed only of what lies inside its folder.

    The root layer is opened alone; every asset path it names (sublayers, references, payloads,
    asset-valued attributes and metadata) is checked with ``confine`` and, when it leads outside,
    removed from the layer in memory (the file is never written) before the layers it names are
    opened and checked the same way, and only then is the stage composed.

    Parameters
    ----------
    path : Path
        The USD file.
    confine : Confinement

    Returns
    -------
    stage : pxr.Usd.Stage
    layers : list of pxr.Sdf.Layer
        Every layer opened; keep them while the stage (or a stage referencing the input) is in
        use, so that USD composes these checked layers and does not read the files again.
    """
    from pxr import Sdf, Usd, UsdUtils

    try:
        root = Sdf.Layer.FindOrOpen(str(path))
    except Exception as error:  # noqa: BLE001 - USD's parse errors carry no type of their own
        raise InputError(f"cannot be opened as USD: {_message(error)}", path) from None
    if root is None:
        raise InputError("cannot be opened as USD", path)
    layers, todo, seen = [root], [root], {root.identifier}
    while todo:
        layer = todo.pop()

        def check(asset_path: str, layer=layer) -> str:
            if not asset_path:
                return asset_path
            absolute = layer.ComputeAbsolutePath(asset_path)
            outer = absolute.split("[", 1)[0]  # a file inside a package: the package itself
            if not outer or confine.allow(outer, what="asset path") is None:
                return ""
            return asset_path

        UsdUtils.ModifyAssetPaths(layer, check)
        for dep in layer.GetCompositionAssetDependencies():
            absolute = layer.ComputeAbsolutePath(dep)
            if absolute in seen:
                continue
            seen.add(absolute)
            try:
                sub = Sdf.Layer.FindOrOpen(absolute)
            except Exception:  # noqa: BLE001 - an unreadable layer composes as missing
                sub = None
            if sub is not None:
                layers.append(sub)
                todo.append(sub)
    return Usd.Stage.Open(root, load=Usd.Stage.LoadAll), layers


def _message(error: Exception) -> str:
    """USD's error text, short; its message may quote bytes of the file that do not decode."""
    try:
        return excerpt(str(error))
    except UnicodeDecodeError:
        return "the parser rejects its content"


def read(path: Path, ctx: ReadContext):
    from pxr import Ar, Usd, UsdGeom, UsdShade

    warnings, textures = ctx.warnings, ctx.textures
    ctx.limits.check_size(path)
    if path.suffix.lower() in (".usd", ".usdc", ".usdz"):
        with open(path, "rb") as handle:
            head = handle.read(8)
        if path.suffix.lower() == ".usdz" and head[:2] != b"PK":
            raise InputError("is not a USDZ package (not a zip archive)", path)
    stage, _layers = open_confined(path, ctx.confine)
    root = stage.GetDefaultPrim()
    if not root or not root.IsValid():
        root = stage.GetPseudoRoot()
    xform_cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    raw = []
    for prim in Usd.PrimRange(root, Usd.TraverseInstanceProxies()):
        if not prim.IsA(UsdGeom.Mesh):
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.ComputeVisibility() == UsdGeom.Tokens.invisible:
            continue
        if imageable.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
            continue
        mesh = UsdGeom.Mesh(prim)
        attrs = (mesh.GetPointsAttr(), mesh.GetFaceVertexCountsAttr(), mesh.GetFaceVertexIndicesAttr())
        if any(a.Get() is None for a in attrs):
            continue
        points, counts, indices = (_array(a.Get(), t, w) for a, t, w in zip(attrs, (np.float64, np.int64, np.int64),
                                                                              (3, 0, 0)))
        if points is None or counts is None or indices is None:
            raise InputError(f"mesh {prim.GetPath()}: points, faceVertexCounts and faceVertexIndices must be "
                             "arrays of numbers", path)
        ctx.limits.check_triangles(len(counts), path)
        if len(points) == 0:
            continue
        if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
            indices = _reverse_polygons(counts, indices)
        transform = np.asarray(xform_cache.GetLocalToWorldTransform(prim), dtype=np.float64).T
        uv, uv_idx = _usd_st(prim, counts, indices, warnings)
        colors = _usd_display_color(prim, len(points))
        normals = None
        n_attr = mesh.GetNormalsAttr()
        if n_attr.HasAuthoredValue() and mesh.GetNormalsInterpolation() in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
            n = _array(n_attr.Get(), np.float64, 3)
            if n is not None and len(n) == len(points):
                normals = n
        texture = texture_path = material = None
        bound, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        if bound:
            material = bound.GetPrim().GetName()
            texture_path, texture = _usd_diffuse_texture(bound, textures, warnings, Ar)
        raw.append(RawMesh(str(prim.GetPath()), points, counts, indices, transform=transform, uv=uv,
                            uv_indices=uv_idx, normals=normals, colors=colors, texture=texture,
                            texture_path=texture_path, material=material))
    meters = float(UsdGeom.GetStageMetersPerUnit(stage))
    up = str(UsdGeom.GetStageUpAxis(stage))
    if not stage.HasAuthoredMetadata("metersPerUnit"):
        warnings.append(f"metersPerUnit is not authored; using USD's fallback {meters}")
    if stage.GetRootLayer().customLayerData.get("usdAutorig:unitsKnown") is False:
        meters = None  # written by us from an input that did not say its units
    return raw, meters, up


def _array(value, dtype, width: int) -> np.ndarray | None:
    """A USD array value as a numpy array of ``dtype``, shape ``(n,)`` (``width`` 0) or ``(n, width)``;
    None when it is not one (e.g. the ``UnregisteredValue`` of an attribute of an unknown type)."""
    if value is None:
        return None
    try:
        out = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError, OverflowError):
        return None
    if (width == 0 and out.ndim != 1) or (width and (out.ndim != 2 or out.shape[1] != width)):
        return None if out.size else out.reshape((0,) + ((width,) if width else ()))
    return out


def _reverse_polygons(counts, indices):
    out = indices.copy()
    start = 0
    for c in counts.tolist():
        out[start + 1 : start + c] = indices[start + 1 : start + c][::-1]
        start += c
    return out


def _usd_st(prim, counts, indices, warnings):
    from pxr import UsdGeom

    api = UsdGeom.PrimvarsAPI(prim)
    pv = next((api.GetPrimvar(n) for n in ("st", "st0", "UVMap", "uv") if api.HasPrimvar(n)), None)
    if pv is None:
        return None, None
    uv = _array(pv.Get(), np.float64, 2)
    if uv is None or len(uv) == 0:
        return None, None
    interp = pv.GetInterpolation()
    pv_idx = _array(pv.GetIndices(), np.int64, 0) if pv.IsIndexed() else None
    pv_idx = None if pv_idx is None or len(pv_idx) == 0 else pv_idx
    if interp == UsdGeom.Tokens.faceVarying:
        idx = pv_idx if pv_idx is not None else np.arange(len(indices), dtype=np.int64)
        if len(idx) != len(indices):
            warnings.append(f"{prim.GetPath()}: faceVarying st has {len(idx)} values for {len(indices)} corners; ignored")
            return None, None
    elif interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        per_point = pv_idx if pv_idx is not None else np.arange(len(uv), dtype=np.int64)
        if len(indices) and (indices.min() < 0 or indices.max() >= len(per_point)):
            warnings.append(f"{prim.GetPath()}: per-point st has {len(per_point)} values, fewer than the points "
                            "the faces use; ignored")
            return None, None
        idx = per_point[indices]
    else:
        warnings.append(f"{prim.GetPath()}: st interpolation '{interp}' is not supported; ignored")
        return None, None
    return uv, idx


def _usd_display_color(prim, n_points):
    from pxr import UsdGeom

    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayColor")
    if not pv or not pv.HasAuthoredValue():
        return None
    values = _array(pv.ComputeFlattened(), np.float32, 3)
    if values is None or len(values) == 0:
        return None
    interp = pv.GetInterpolation()
    if interp == UsdGeom.Tokens.constant or len(values) == 1:
        return np.repeat(values[:1], n_points, axis=0)
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and len(values) == n_points:
        return values
    return None


def _usd_diffuse_texture(material, textures, warnings, Ar):
    from pxr import Sdf, UsdShade

    surface = material.ComputeSurfaceSource()[0]
    if not surface:
        return None, None
    diffuse = surface.GetInput("diffuseColor")
    if not diffuse or not diffuse.HasConnectedSource():
        return None, None
    source = diffuse.GetConnectedSources()[0][0].source
    shader = UsdShade.Shader(source.GetPrim())
    file_input = shader.GetInput("file")
    if not file_input:
        return None, None
    asset = file_input.Get()
    if not isinstance(asset, Sdf.AssetPath) or not asset.path:
        return None, None
    resolved = asset.resolvedPath
    label = asset.path
    if not textures:
        return label, None
    if not resolved:
        warnings.append(f"texture {label} is missing; loaded without it")
        return label, None
    try:
        stream = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
        data = bytes(memoryview(stream.GetBuffer())) if stream else None
    except Exception:
        data = None
    if not data:
        warnings.append(f"texture {label} cannot be opened; loaded without it")
        return label, None
    return label, read_image(data, warnings, label)
