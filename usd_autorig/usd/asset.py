"""
asset.py
--------

The output USD component asset that every later stage adds prims to.

Layout of the stage (``<Name>`` is the input file's stem made a valid prim name)::

    /<Name>                 Xform, kind = component, assetInfo; the defaultPrim
        Geom/...            the head meshes: for a USD input, a reference to the
                            untouched source's default prim; otherwise the source
                            meshes converted once (points, polygons, UVs, normals,
                            colours, material and texture)
        Materials/...       converted materials (non-USD inputs)
        Rig                 Scope holding the Autorig prims (landmarks, muscles,
                            skull, expressions)

The stage lives in memory (an anonymous layer) until :func:`save_asset`
writes it atomically as ``.usda``, ``.usdc`` or a ``.usdz`` package.
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from usd_autorig import __version__
from usd_autorig.errors import OutputError
from usd_autorig.head import Head
from usd_autorig.io.atomic import check_writable, staged_many
from usd_autorig.io.confine import Confinement, check_outputs
from usd_autorig.io.usd import open_confined
from usd_autorig.usd import schema

__all__ = ["Asset", "add_meshes", "create_asset", "save_asset", "apply_rig_api", "detach_rig", "rig_layer_name", "prim_name",
           "OUTPUT_EXTENSIONS"]

OUTPUT_EXTENSIONS = (".usda", ".usdc", ".usd", ".usdz")

#: metres per unit written when the input does not say (recorded as unknown in customLayerData)
FALLBACK_METERS_PER_UNIT = 0.01


def prim_name(text: str, fallback: str = "Head") -> str:
    """A valid USD prim name from arbitrary text (``"my head.v2"`` -> ``"my_head_v2"``)."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", str(text)).strip("_")
    if not name:
        name = fallback
    if name[0].isdigit():
        name = "_" + name
    return name


@dataclass(eq=False)
class Asset:
    """An output stage under construction.

    Attributes
    ----------
    stage : pxr.Usd.Stage
        In memory; compose-able (references to the source resolve).
    head : Head
        The head the asset is built from.
    root_path, geom_path, rig_path : pxr.Sdf.Path
        The component root, the geometry scope and the Autorig scope.
    mesh_paths : tuple of pxr.Sdf.Path
        The Mesh prim of each ``head.meshes`` entry, in order.
    skin_index : int
        Which mesh is the head skin (carries ``AutorigRigAPI``).
    sidecars : dict
        Files written next to the output (textures of non-USD inputs):
        file name relative to the output's folder -> bytes.
    source_stage, source_layers
        For a USD input: its stage composed only of what lies inside its folder, and its layers.
    meters_per_unit_known : bool
        Whether the input said its units.
    """

    stage: object
    head: Head
    root_path: object
    geom_path: object
    rig_path: object
    mesh_paths: tuple
    skin_index: int
    sidecars: dict = field(default_factory=dict)
    meters_per_unit_known: bool = True
    #: a USD input's stage composed of the checked layers only (:func:`usd_autorig.io.usd.open_confined`),
    #: and those layers, held so that the output's reference composes them and not the files again
    source_stage: object = None
    source_layers: list = field(default_factory=list)

    @property
    def skin_path(self):
        return self.mesh_paths[self.skin_index]

    def file_to_local(self, index: int | None = None) -> NDArray[np.float64]:
        """(4, 4) float64: file space -> the local space of mesh ``index`` (default: the skin)."""
        mesh = self.head.meshes[self.skin_index if index is None else index]
        return np.linalg.inv(mesh.transform)


def _skin_index(head: Head) -> int:
    counts = np.bincount(head.face_mesh, minlength=len(head.meshes))
    return int(np.argmax(counts))


def create_asset(head: Head, output_path: str | Path, *, name: str | None = None,
                 meters_per_unit: float | None = None) -> Asset:
    """Start the output asset for ``head``.

    Parameters
    ----------
    head : Head
        The loaded input.
    output_path : str or Path
        Where :func:`save_asset` will write; used for relative asset paths and
        sidecar names. Its extension must be ``.usda``, ``.usdc``, ``.usd`` or ``.usdz``.
    name : str, optional
        Root prim name; default from the input file name.
    meters_per_unit : float, optional
        Override the stage units (default: the input's, else 0.01 marked unknown).

    Returns
    -------
    Asset
    """
    schema.register()
    from pxr import Kind, Sdf, Usd, UsdGeom

    output_path = Path(output_path).absolute()
    if output_path.suffix.lower() not in OUTPUT_EXTENSIONS:
        raise OutputError(f"unsupported output type '{output_path.suffix}'; use {', '.join(OUTPUT_EXTENSIONS)}", output_path)
    layer = Sdf.Layer.CreateAnonymous(output_path.stem + ".usda")
    stage = Usd.Stage.Open(layer)
    root_name = prim_name(name or Path(head.path).stem)
    root_path = Sdf.Path("/" + root_name)
    root = UsdGeom.Xform.Define(stage, root_path).GetPrim()
    stage.SetDefaultPrim(root)
    Usd.ModelAPI(root).SetKind(Kind.Tokens.component)
    Usd.ModelAPI(root).SetAssetName(root_name)
    Usd.ModelAPI(root).SetAssetIdentifier(Sdf.AssetPath(output_path.name))
    Usd.ModelAPI(root).SetAssetVersion(__version__)

    known = head.meters_per_unit is not None
    mpu = meters_per_unit or head.meters_per_unit or FALLBACK_METERS_PER_UNIT
    UsdGeom.SetStageMetersPerUnit(stage, float(mpu))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if head.up_axis == "Z" else UsdGeom.Tokens.y)
    layer.customLayerData = {
        "usdAutorig:version": __version__,
        "usdAutorig:source": os.path.basename(head.path),
        "usdAutorig:unitsKnown": bool(known or meters_per_unit),
    }

    geom_path = root_path.AppendChild("Geom")
    rig_path = root_path.AppendChild("Rig")
    asset = Asset(stage=stage, head=head, root_path=root_path, geom_path=geom_path, rig_path=rig_path,
                  mesh_paths=(), skin_index=_skin_index(head), meters_per_unit_known=known)
    if head.format in ("usd", "usda", "usdc", "usdz"):
        asset.mesh_paths = _reference_usd_source(asset, head, geom_path)
    else:
        asset.mesh_paths = _convert_meshes(asset, output_path)
    UsdGeom.Scope.Define(stage, rig_path)
    return asset


# ---------------------------------------------------------------------------
# USD input: reference, never touch
# ---------------------------------------------------------------------------


def _reference_usd_source(asset: Asset, head: Head, geom_path) -> tuple:
    from pxr import Kind, Sdf, Usd, UsdGeom

    stage = asset.stage
    # the same confined layers the loader read (what lies outside the input's folder removed)
    source, asset.source_layers = open_confined(Path(head.path), Confinement(head.path))
    asset.source_stage = source
    default = source.GetDefaultPrim()
    geom = UsdGeom.Xform.Define(stage, geom_path).GetPrim()
    # the source's root is usually a component itself: inside ours it is a part
    Usd.ModelAPI(geom).SetKind(Kind.Tokens.subcomponent)
    refs = geom.GetReferences()
    if default and default.IsValid():
        refs.AddReference(os.path.abspath(head.path))
        prefix = default.GetPath()
    else:
        # no default prim: reference the first root prim holding our meshes
        first = Sdf.Path(head.meshes[0].name).GetPrefixes()[0]
        refs.AddReference(os.path.abspath(head.path), first)
        prefix = first
    # the reference replaces the source root's own transform: keep world placement
    # by authoring nothing here (a reference carries the referenced prim's xformOps)
    paths = []
    for mesh in head.meshes:
        src = Sdf.Path(mesh.name)
        paths.append(src.ReplacePrefix(prefix, geom_path))
    for p in paths:
        if not stage.GetPrimAtPath(p).IsValid():
            raise OutputError(f"the referenced source mesh {p} does not compose in the output", head.path)
    return tuple(paths)


# ---------------------------------------------------------------------------
# other inputs: convert once
# ---------------------------------------------------------------------------


def _convert_meshes(asset: Asset, output_path: Path) -> tuple:
    from pxr import UsdGeom

    stage, head = asset.stage, asset.head
    UsdGeom.Scope.Define(stage, asset.geom_path)
    used: set[str] = set()
    paths = []
    materials: dict[tuple, object] = {}
    for i, mesh in enumerate(head.meshes):
        name = _unique_name(mesh, i, used)
        paths.append(_define_mesh(asset, output_path, mesh, asset.geom_path.AppendChild(name), i, materials))
    return tuple(paths)


def _unique_name(mesh, i: int, taken: set[str]) -> str:
    """A prim name for source mesh ``i`` not in ``taken`` (added to it)."""
    name = prim_name(mesh.name.split("/")[-1], f"mesh{i}")
    while name in taken:
        name = f"{name}_{i}"
    taken.add(name)
    return name


def add_meshes(asset: Asset, head: Head, output_path: str | Path) -> None:
    """Add the meshes ``head`` has beyond the asset's own (made by the rig, e.g. a mouth bag) to the asset.

    ``head`` is the asset's head with meshes appended (same points and order before them);
    each new mesh is authored under the geometry scope (converted as a non-USD input's
    meshes are, also when the rest is a reference) and ``asset.head`` becomes ``head``.
    """
    from pxr import UsdGeom

    output_path = Path(output_path).absolute()
    known = len(asset.mesh_paths)
    if len(head.meshes) < known or any(a is not b for a, b in zip(head.meshes, asset.head.meshes)):
        raise OutputError("the head to add meshes from does not extend the asset's head", output_path)
    taken = {c.GetName() for c in asset.stage.GetPrimAtPath(asset.geom_path).GetAllChildren()}
    if not asset.stage.GetPrimAtPath(asset.geom_path):
        UsdGeom.Scope.Define(asset.stage, asset.geom_path)
    paths = list(asset.mesh_paths)
    materials: dict = {}
    for i in range(known, len(head.meshes)):
        mesh = head.meshes[i]
        name = _unique_name(mesh, i, taken)
        paths.append(_define_mesh(asset, output_path, mesh, asset.geom_path.AppendChild(name), i, materials))
    asset.mesh_paths = tuple(paths)
    asset.head = head


def _define_mesh(asset: Asset, output_path: Path, mesh, path, i: int, materials: dict):
    """Author one converted source mesh at ``path``; returns the path."""
    from pxr import Gf, Sdf, UsdGeom, UsdShade, Vt

    stage = asset.stage
    usd_mesh = UsdGeom.Mesh.Define(stage, path)
    points = Vt.Vec3fArray.FromNumpy(mesh.points.astype(np.float32))
    usd_mesh.CreatePointsAttr(points)
    usd_mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(mesh.face_vertex_counts.astype(np.int32)))
    usd_mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.face_vertex_indices.astype(np.int32)))
    usd_mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    usd_mesh.CreateExtentAttr(UsdGeom.PointBased.ComputeExtent(points))
    if mesh.normals is not None:
        usd_mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(mesh.normals.astype(np.float32)))
        usd_mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    pv_api = UsdGeom.PrimvarsAPI(usd_mesh)
    if mesh.uv is not None:
        st = pv_api.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(mesh.uv.astype(np.float32)))
        st.SetIndices(Vt.IntArray.FromNumpy(mesh.uv_indices.astype(np.int32)))
    if mesh.colors is not None:
        dc = pv_api.CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex)
        dc.Set(Vt.Vec3fArray.FromNumpy(mesh.colors[:, :3].astype(np.float32)))
    if not np.allclose(mesh.transform, np.eye(4)):
        usd_mesh.AddTransformOp().Set(Gf.Matrix4d(mesh.transform.T.tolist()))
    if mesh.texture is not None and mesh.uv is not None:
        key = (mesh.texture_path, mesh.material, mesh.texture.shape) if mesh.texture_path != "<embedded>" \
            else ("<embedded>", i)
        if key not in materials:
            materials[key] = _define_material(asset, output_path, mesh, len(materials))
        UsdShade.MaterialBindingAPI.Apply(usd_mesh.GetPrim()).Bind(materials[key])
    elif mesh.texture is None and mesh.colors is not None and np.ptp(mesh.colors[:, :3], axis=0).max() == 0:
        # one colour (a made part such as the mouth bag): a plain material, so renderers that ignore
        # displayColor (AR Quick Look) show it too
        key = ("<constant>", tuple(float(x) for x in mesh.colors[0, :3]))
        if key not in materials:
            materials[key] = _constant_material(asset, mesh, key[1])
        UsdShade.MaterialBindingAPI.Apply(usd_mesh.GetPrim()).Bind(materials[key])
    return path


def _constant_material(asset: Asset, mesh, color):
    from pxr import Gf, Sdf, UsdGeom, UsdShade

    stage = asset.stage
    mat_path = asset.root_path.AppendChild("Materials").AppendChild(prim_name(mesh.material or mesh.name, "Plain"))
    UsdGeom.Scope.Define(stage, mat_path.GetParentPath())
    material = UsdShade.Material.Define(stage, mat_path)
    surface = UsdShade.Shader.Define(stage, mat_path.AppendChild("PreviewSurface"))
    surface.CreateIdAttr("UsdPreviewSurface")
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
    surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.9)
    surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    return material


def _define_material(asset: Asset, output_path: Path, mesh, index: int):
    from pxr import Sdf, UsdShade

    stage = asset.stage
    mat_name = prim_name(mesh.material or f"material{index}", f"material{index}")
    mat_path = asset.root_path.AppendChild("Materials").AppendChild(mat_name)
    if stage.GetPrimAtPath(mat_path):
        mat_path = mat_path.GetParentPath().AppendChild(f"{mat_name}_{index}")
    from pxr import UsdGeom

    UsdGeom.Scope.Define(stage, mat_path.GetParentPath())
    material = UsdShade.Material.Define(stage, mat_path)
    surface = UsdShade.Shader.Define(stage, mat_path.AppendChild("PreviewSurface"))
    surface.CreateIdAttr("UsdPreviewSurface")
    surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.7)
    surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
    reader = UsdShade.Shader.Define(stage, mat_path.AppendChild("stReader"))
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    texture = UsdShade.Shader.Define(stage, mat_path.AppendChild("diffuseTexture"))
    texture.CreateIdAttr("UsdUVTexture")
    sidecar = _texture_sidecar(asset, output_path, mesh, mat_path.name)
    texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(sidecar))
    texture.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
    texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(texture.ConnectableAPI(), "rgb")
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    return material


def _texture_sidecar(asset: Asset, output_path: Path, mesh, material_name: str) -> str:
    """Name (relative to the output folder) of the texture file written beside the output."""
    folder = f"{output_path.stem}_textures"
    src = mesh.texture_path
    if src and src != "<embedded>" and os.path.isfile(src):
        data = Path(src).read_bytes()
        ext = Path(src).suffix.lower() or ".png"
    else:
        import io

        from PIL import Image

        buf = io.BytesIO()
        Image.fromarray(mesh.texture).save(buf, format="PNG", optimize=False)
        data, ext = buf.getvalue(), ".png"
    rel = f"{folder}/{material_name}{ext}"
    asset.sidecars[rel] = data
    return "./" + rel


# ---------------------------------------------------------------------------
# the rig API
# ---------------------------------------------------------------------------


def apply_rig_api(asset: Asset, *, landmarks=(), muscles=(), skull=None, expressions=(),
                  predictor: str = "") -> None:
    """Apply ``AutorigRigAPI`` to the skin mesh and link the rig's prims.

    Parameters
    ----------
    asset : Asset
    landmarks, muscles, expressions : sequence of Sdf.Path, str or Usd.Prim
        Prims of the rig (in blendshape order for expressions).
    skull : Sdf.Path, str or Usd.Prim, optional
    predictor : str
        Name / method / version of the muscle predictor used.
    """
    from pxr import Sdf

    def paths(items):
        return [Sdf.Path(str(p.GetPath() if hasattr(p, "GetPath") else p)) for p in items]

    landmarks, muscles, expressions = paths(landmarks), paths(muscles), paths(expressions)
    skull = None if skull is None else paths([skull])[0]
    prim = asset.stage.GetPrimAtPath(asset.skin_path)
    prim.ApplyAPI(schema.RIG_API)
    prim.GetRelationship("autorig:skin").SetTargets([asset.skin_path])
    prim.GetRelationship("autorig:landmarks").SetTargets(list(landmarks))
    prim.GetRelationship("autorig:muscles").SetTargets(list(muscles))
    prim.GetRelationship("autorig:skull").SetTargets([skull] if skull is not None else [])
    prim.GetRelationship("autorig:expressions").SetTargets(list(expressions))
    prim.GetAttribute("autorig:version").Set(__version__)
    prim.GetAttribute("autorig:predictor").Set(predictor)
    prim.GetAttribute("autorig:sourceAsset").Set(os.path.basename(asset.head.path))


def rig_layer_name(output_path: str | Path) -> str:
    """File name of the sidecar rig layer written beside ``output_path`` (``head.usdz`` -> ``head_rig.usda``)."""
    return f"{Path(output_path).stem}_rig.usda"


def detach_rig(asset: Asset, output_path: str | Path, *, keep: bool) -> bytes | None:
    """Take the Autorig data out of the asset's layer, for destinations that allow only standard prims.

    Removes ``<root>/Rig`` (the Autorig prims) and the skin mesh's ``AutorigRigAPI``
    (its ``autorig:*`` properties) from the asset's root layer. With ``keep``,
    returns them as a sidecar layer (``.usda`` bytes, to be written beside the
    output as :func:`rig_layer_name`) whose sublayer is the output itself:
    opening the sidecar composes the whole rig again; the output alone stays
    standard UsdSkel (for AR Quick Look, game engines).

    Parameters
    ----------
    asset : Asset
    output_path : str or Path
        The asset's final path (the sidecar names it relative to its own folder).
    keep : bool
        Return the sidecar (True) or drop the rig data (False: returns None).
    """
    from pxr import Sdf

    layer = asset.stage.GetRootLayer()
    sidecar = Sdf.Layer.CreateAnonymous(".usda") if keep else None
    if sidecar is not None:
        sidecar.subLayerPaths.append("./" + Path(output_path).name)
        sidecar.customLayerData = {"usdAutorig:rigOf": Path(output_path).name}
        sidecar.defaultPrim = layer.defaultPrim
        for key in ("metersPerUnit", "upAxis"):
            if layer.pseudoRoot.HasInfo(key):
                sidecar.pseudoRoot.SetInfo(key, layer.pseudoRoot.GetInfo(key))
    rig = layer.GetPrimAtPath(asset.rig_path)
    if rig is not None:
        if sidecar is not None:
            Sdf.CreatePrimInLayer(sidecar, asset.rig_path.GetParentPath())
            if not Sdf.CopySpec(layer, asset.rig_path, sidecar, asset.rig_path):
                raise OutputError("the rig prims could not be copied to the sidecar layer", output_path)
        del rig.nameParent.nameChildren[rig.name]
    skin = layer.GetPrimAtPath(asset.skin_path)
    if skin is not None:
        names = [name for name in skin.properties.keys() if name.startswith("autorig:")]
        if sidecar is not None:
            over = Sdf.CreatePrimInLayer(sidecar, asset.skin_path)
            over.specifier = Sdf.SpecifierOver
            for name in names:
                Sdf.CopySpec(layer, asset.skin_path.AppendProperty(name), sidecar, asset.skin_path.AppendProperty(name))
            over.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[schema.RIG_API]))
        for name in names:
            skin.RemoveProperty(skin.properties[name])
        ops = skin.GetInfo("apiSchemas") if skin.HasInfo("apiSchemas") else None
        if ops is not None:
            kept = [a for a in ops.prependedItems if a != schema.RIG_API]
            if kept or ops.explicitItems or ops.appendedItems:
                skin.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=kept, appendedItems=list(ops.appendedItems)))
            else:
                skin.ClearInfo("apiSchemas")
    if sidecar is None:
        return None
    return sidecar.ExportToString().encode("utf-8")


# ---------------------------------------------------------------------------
# saving
# ---------------------------------------------------------------------------


def _fix_zip_times(path: Path) -> None:
    """Set every entry's modification time in a zip to 1980-01-01 00:00, in place.

    USD's package writer stamps the current time; rewriting the stamps (same
    size, same offsets, so the 64-byte alignment USDZ requires is kept) makes
    the same input give the same bytes.
    """
    import struct
    import zipfile

    with zipfile.ZipFile(path) as zf:
        offsets = [info.header_offset for info in zf.infolist()]
        start_dir = zf.start_dir
    data = bytearray(path.read_bytes())
    stamp = struct.pack("<HH", 0, (0 << 9) | (1 << 5) | 1)  # time 00:00:00, date 1980-01-01
    for offset in offsets:
        if data[offset : offset + 4] != b"PK\x03\x04":
            raise OutputError("unexpected USDZ layout (local header)", path)
        data[offset + 10 : offset + 14] = stamp
    pos = start_dir
    while data[pos : pos + 4] == b"PK\x01\x02":
        data[pos + 12 : pos + 16] = stamp
        n, m, k = struct.unpack("<HHH", data[pos + 28 : pos + 34])
        pos += 46 + n + m + k
    path.write_bytes(bytes(data))


def _relative_asset_paths(layer, folder: Path) -> None:
    """Rewrite absolute asset paths in ``layer`` relative to ``folder`` (so the asset relocates)."""
    from pxr import UsdUtils

    def relative(path: str) -> str:
        if path and os.path.isabs(path):
            rel = os.path.relpath(path, folder)
            return rel if rel.startswith(".") else "./" + rel
        return path

    UsdUtils.ModifyAssetPaths(layer, relative)


def save_asset(asset: Asset, output_path: str | Path, *, extra: dict | None = None,
               late: dict | None = None) -> list[Path]:
    """Write the asset (and its sidecars) atomically.

    Parameters
    ----------
    asset : Asset
    output_path : str or Path
        ``.usda``, ``.usdc``, ``.usd`` (crate) or ``.usdz`` (a package holding
        the layer, the referenced source and the textures).
    extra : dict, optional
        More files to write in the same transaction: path -> bytes.
    late : dict, optional
        Files made last, once every other file exists under its temporary
        name (e.g. a report that gives file sizes): path -> callable taking
        ``{final path: temporary path}`` and returning bytes.

    Returns
    -------
    list of Path
        Every file written.
    """
    output_path = Path(output_path).absolute()
    ext = output_path.suffix.lower()
    if ext not in OUTPUT_EXTENSIONS:
        raise OutputError(f"unsupported output type '{output_path.suffix}'", output_path)
    check_writable(output_path)
    folder = output_path.parent
    layer = asset.stage.GetRootLayer()
    finals = [output_path]
    payloads = [None]
    made_dirs = []
    if ext != ".usdz":
        for rel, data in sorted(asset.sidecars.items()):
            sub = (folder / rel).parent
            if not sub.exists():
                sub.mkdir(parents=True)
                made_dirs.append(sub)
            finals.append(folder / rel)
            payloads.append(data)
    # no output (texture sidecars included) replaces a file the input read, or another output
    check_outputs(finals + [Path(p) for p in (extra or {})] + [Path(p) for p in (late or {})], asset.head.files)
    try:
        _write_all(asset, layer, output_path, ext, folder, finals, payloads, extra, late)
    except BaseException:
        for sub in reversed(made_dirs):
            if sub.is_dir() and not any(sub.iterdir()):
                sub.rmdir()
        raise
    return finals


def _write_all(asset, layer, output_path, ext, folder, finals, payloads, extra, late) -> None:
    from pxr import Sdf, UsdUtils

    for path, data in sorted((extra or {}).items(), key=lambda kv: str(kv[0])):
        finals.append(Path(path).absolute())
        payloads.append(data)
    n_early = len(finals)
    late_items = sorted((late or {}).items(), key=lambda kv: str(kv[0]))
    for path, _ in late_items:
        finals.append(Path(path).absolute())
    with staged_many(finals) as temps:
        for tmp, data in zip(temps[1:n_early], payloads[1:]):
            tmp.write_bytes(data)
        out = Sdf.Layer.CreateAnonymous(".usda")
        out.TransferContent(layer)
        _relative_asset_paths(out, folder)
        if ext == ".usdz":
            with tempfile.TemporaryDirectory(prefix="usdautorig-") as work:
                work = Path(work)
                for rel, data in asset.sidecars.items():
                    (work / rel).parent.mkdir(parents=True, exist_ok=True)
                    (work / rel).write_bytes(data)
                out2 = Sdf.Layer.CreateAnonymous(".usda")
                out2.TransferContent(layer)
                if asset.source_stage is not None:
                    # a USD input goes in flattened from its checked layers: the package holds what
                    # the rig composes, never a file the input names outside its folder
                    source = os.path.abspath(asset.head.path)
                    flat = f"source/{Path(source).stem}.usdc"
                    (work / "source").mkdir()
                    if not asset.source_stage.Flatten().Export(str(work / flat)):
                        raise OutputError("the flattened source could not be written", output_path)
                    UsdUtils.ModifyAssetPaths(out2, lambda p: str(work / flat) if p == source else p)
                _relative_asset_paths(out2, work)
                inner = work / (output_path.stem + ".usdc")
                if not out2.Export(str(inner)):
                    raise OutputError("the USD layer could not be written", output_path)
                if not UsdUtils.CreateNewUsdzPackage(str(inner), str(temps[0])):
                    raise OutputError("the USDZ package could not be written", output_path)
                _fix_zip_times(temps[0])
        else:
            fmt = "usdc" if ext in (".usdc", ".usd") else "usda"
            if not out.Export(str(temps[0]), args={"format": fmt}):
                raise OutputError("the USD layer could not be written", output_path)
        written = dict(zip(finals[:n_early], temps[:n_early]))
        for (_path, make), tmp in zip(late_items, temps[n_early:]):
            tmp.write_bytes(make(written))
