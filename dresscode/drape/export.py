"""Export a draped garment: GLB (glTF 2.0 metallic-roughness, panel UVs), OBJ + MTL + PNG maps, the body.

Material. Without one, the fabric is ``DEFAULT_COLOR``. With one (a ``MaterialMaps`` or a material
folder, see ``dresscode.texture.export``) the GLB's material has ``baseColorTexture`` (the diffuse,
sRGB) under a WHITE ``baseColorFactor`` (viewers multiply the two), ``normalTexture`` (the project's
maps are OpenGL Y+, glTF's own convention: stored as they are) and ``metallicRoughnessTexture`` (R
occlusion 1, unused; G roughness; B metallic 0) with ``metallicFactor`` 0 and ``roughnessFactor`` 1.
Every texture samples with REPEAT wrapping and mipmaps; the images are embedded in the GLB. The
folder gets ``diffuse.png``, ``normal.png`` and ``roughness.png`` beside the OBJ (a material folder's
own files: ``read_material(folder)`` reads them back), named by the MTL: ``map_Kd``, ``norm`` and
``map_Bump`` (the normal map), ``map_Pr``.

Scale. u, v = panel-local cm from the panel's lower-left corner / ``tile_cm``: one tile covers
``tile_cm`` x ``tile_cm`` cm of fabric on every panel, the image's x along the panel's +x and its top
row towards the panel's top (+v, the normal map's +Y). By default a material's tile is its own size
(``MaterialMaps.tile_cm``: the map's pixels at the fabric scale the maps are drawn at, 512 px = 25 cm),
so the print has one scale whatever the map's resolution; without a material the UVs are as meshed
(the drape's ``uv_tile_cm``).

Geometry. The panels' vertices stay apart (UVs are per panel), with normals computed on the welded
mesh so that seams shade smoothly. Metres, y up, +z front (glTF's own convention). The body is a
node of its own named ``body`` (``body=False`` leaves it out) and ``body.obj``.

Names. Garment and panel names reach node, group, material and folder names only through
:func:`safe_name` (letters, digits, ``_ . -``): no name can start a new line in an OBJ or MTL.

    write_garment(result, "out/tee")                  # garment.glb, .obj, .mtl, stats.json, body.obj
    write_garment(result, "out/tee", material=maps)   # ... and diffuse.png, normal.png, roughness.png
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from dresscode.data.atomic import atomic_write_text, atomic_write_with
from dresscode.texture.export import MAP_FILES, read_material
from dresscode.texture.maps import MaterialMaps, encode_normal

__all__ = ["BODY_NODE", "DEFAULT_COLOR", "as_material", "body_trimesh", "garment_trimesh", "garment_uv",
           "material_pixels", "metallic_roughness", "safe_name", "stats_json", "welded_normals", "write_garment",
           "write_glb", "write_maps", "write_obj", "write_outfit"]

DEFAULT_COLOR = (0.31, 0.47, 0.65, 1.0)  # linear RGBA base colour when no texture is given
LAYER_COLORS = ((0.31, 0.47, 0.65, 1.0), (0.56, 0.20, 0.18, 1.0), (0.29, 0.45, 0.25, 1.0), (0.62, 0.50, 0.22, 1.0))
TEXTURED_COLOR = (1.0, 1.0, 1.0, 1.0)  # base colour factor under a texture: white, so the texture alone shows
BODY_COLOR = (0.67, 0.64, 0.60, 1.0)  # linear; a light warm mannequin grey (sRGB #D6D2CB, the renderer's)
BODY_NODE = "body"  # the GLB node (and mesh) name of the body
FABRIC = "fabric"  # the garment's material name
SAMPLER = {"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}  # LINEAR, LINEAR_MIPMAP_LINEAR, REPEAT
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


# --- names and maps ------------------------------------------------------------------------------

def safe_name(name, *, fallback: str = "garment") -> str:
    """``name`` as an identifier every OBJ, MTL and glTF reader takes whole: each run of characters
    other than letters, digits and ``_ . -`` becomes ``_``, at most 64 characters, ``fallback`` if empty."""
    return _UNSAFE.sub("_", str(name)).strip("_.")[:64] or fallback


def _unique(names) -> list[str]:
    """Safe names, distinct: a name met again gets ``_2``, ``_3`` ..."""
    out: list[str] = []
    for name in names:
        base = safe_name(name)
        candidate, k = base, 1
        while candidate in out:
            k += 1
            candidate = f"{base}_{k}"
        out.append(candidate)
    return out


def _file_name(name: str) -> str:
    """A file name written into an OBJ or MTL: returned if it is one safe word, else ValueError."""
    if safe_name(name, fallback="") != name:
        raise ValueError(f"{name!r}: an OBJ/MTL file reference must be letters, digits and _ . - only")
    return name


def as_material(material) -> MaterialMaps:
    """A ``MaterialMaps`` as it is, or the one a material folder holds (``read_material``)."""
    if isinstance(material, MaterialMaps):
        return material
    if isinstance(material, (str, os.PathLike)):
        return read_material(material)
    raise TypeError(f"material must be a MaterialMaps or a material folder, got {type(material).__name__}")


def material_pixels(material) -> dict[str, np.ndarray]:
    """The 8-bit maps of a material (``MaterialMaps`` or a material folder) as its PNGs store them:
    "diffuse" (H, W, 3) sRGB, "normal" (H, W, 3) OpenGL Y+ (0.5 + 0.5 n), "roughness" (H, W) linear."""
    material = as_material(material)

    def u8(a):
        return (np.clip(a, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)

    return {"diffuse": u8(material.diffuse), "normal": u8(encode_normal(material.normal)),
            "roughness": u8(material.roughness)}


def metallic_roughness(roughness: np.ndarray) -> np.ndarray:
    """(H, W) uint8 roughness -> (H, W, 3) uint8 glTF metallicRoughness: R 255 (occlusion 1, unused),
    G roughness, B 0 (metallic)."""
    r = np.asarray(roughness, dtype=np.uint8)
    return np.stack([np.full_like(r, 255), r, np.zeros_like(r)], axis=-1)


# --- meshes --------------------------------------------------------------------------------------

def welded_normals(particles: np.ndarray, welded_faces: np.ndarray, weld: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals on the welded mesh, mapped to the unwelded vertices -> (n, 3)."""
    tri = particles[welded_faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # (m, 3), length = 2 area
    acc = np.zeros_like(particles)
    for c in range(3):
        np.add.at(acc, welded_faces[:, c], fn)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    acc = np.where(norm > 1e-20, acc / np.maximum(norm, 1e-20), np.array([0.0, 0.0, 1.0]))
    return acc[weld]


def garment_uv(result, tile_cm: float | None = None) -> np.ndarray:
    """(n, 2) panel UVs with one texture tile per ``tile_cm`` cm of fabric (None: as meshed, ``uv_tile_cm``)."""
    uv = result.garment.uv
    if tile_cm is None:
        return uv
    if not (np.isfinite(tile_cm) and tile_cm > 0):
        raise ValueError(f"tile_cm must be a positive number of centimetres, got {tile_cm}")
    return uv * (result.config.uv_tile_cm / float(tile_cm))


def _fabric(color, material):
    """The garment's PBRMaterial: a flat ``color``, or the textures of ``material`` under white."""
    from PIL import Image
    from trimesh.visual.material import PBRMaterial

    if material is None:
        return PBRMaterial(name=FABRIC, baseColorFactor=np.asarray(color, float), metallicFactor=0.0,
                           roughnessFactor=0.85, doubleSided=True)
    pixels = material_pixels(material)
    return PBRMaterial(name=FABRIC, baseColorFactor=np.asarray(TEXTURED_COLOR), metallicFactor=0.0,
                       roughnessFactor=1.0, doubleSided=True, baseColorTexture=Image.fromarray(pixels["diffuse"]),
                       normalTexture=Image.fromarray(pixels["normal"]),
                       metallicRoughnessTexture=Image.fromarray(metallic_roughness(pixels["roughness"])))


def garment_trimesh(result, *, color=DEFAULT_COLOR, material=None, tile_cm: float | None = None):
    """``trimesh.Trimesh`` of a draped garment: unwelded vertices, panel UVs, a PBR material.

    ``material``: None (the flat linear ``color``), a ``MaterialMaps`` or a material folder (textures
    under a white factor); ``tile_cm``: fabric per texture tile (see the module docstring)."""
    import trimesh
    from trimesh.visual.texture import TextureVisuals

    g = result.garment
    normals = welded_normals(result.particles, g.welded_faces, g.weld)
    mesh = trimesh.Trimesh(vertices=result.vertices, faces=g.faces, vertex_normals=normals, process=False,
                           visual=TextureVisuals(uv=garment_uv(result, tile_cm), material=_fabric(color, material)))
    name = safe_name(g.name)
    mesh.metadata["name"] = f"{name}_garment" if name == BODY_NODE else name
    return mesh


def body_trimesh(body):
    """``trimesh.Trimesh`` of the body (``.vertices`` m, ``.faces``), smooth normals, named ``body``."""
    import trimesh
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    material = PBRMaterial(name=BODY_NODE, baseColorFactor=np.asarray(BODY_COLOR), metallicFactor=0.0,
                           roughnessFactor=0.75, doubleSided=False)
    mesh = trimesh.Trimesh(vertices=np.asarray(body.vertices, float), faces=np.asarray(body.faces), process=False,
                           visual=TextureVisuals(material=material))
    mesh.vertex_normals  # noqa: B018 -- computed now, so that the GLB carries them (smooth shading)
    mesh.metadata["name"] = BODY_NODE
    return mesh


# --- files ---------------------------------------------------------------------------------------

def _mtl(name: str, color, textures: Mapping[str, str] | None) -> str:
    """MTL text of one material: a flat linear ``color``, or the maps {role: file} under white."""
    if not textures:
        r, g, b = color[:3]
        return (f"# dresscode fabric (PBR in garment.glb)\nnewmtl {name}\nKa 0 0 0\nKd {r:.4f} {g:.4f} {b:.4f}\n"
                f"Ks 0.04 0.04 0.04\nNs 10\nd 1\nillum 2\nPr 0.85\nPm 0\n")
    files = {role: _file_name(textures[role]) for role in MAP_FILES}
    return (f"# dresscode fabric (PBR in garment.glb): diffuse sRGB, normal OpenGL Y+, roughness linear\n"
            f"newmtl {name}\nKa 0 0 0\nKd 1 1 1\nKs 0.04 0.04 0.04\nKe 0 0 0\nNs 10\nd 1\nillum 2\nPr 1\nPm 0\n"
            f"map_Kd {files['diffuse']}\nnorm {files['normal']}\nmap_Bump {files['normal']}\n"
            f"map_Pr {files['roughness']}\n")


def write_obj(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray, *, uv: np.ndarray | None = None,
              normals: np.ndarray | None = None, groups: list[tuple[str, np.ndarray]] | None = None,
              material: str | None = None, color=DEFAULT_COLOR, textures: Mapping[str, str] | None = None) -> Path:
    """Wavefront OBJ (+ MTL beside it when ``material`` is named), atomically.

    vertices (n, 3), faces (m, 3) 0-based; uv (n, 2) and normals (n, 3) share the vertex index;
    groups: (name, face indices) pairs written as ``g`` groups (one per panel); ``textures``: {role:
    file name} of the maps beside the OBJ ("diffuse", "normal", "roughness"), named by the MTL.
    Group and material names pass through :func:`safe_name`; file names must be safe already."""
    path = Path(path)
    material = None if material is None else safe_name(material, fallback=FABRIC)
    lines = ["# dresscode draped garment, metres, y up, +z front"]
    if material:
        lines.append(f"mtllib {_file_name(path.with_suffix('.mtl').name)}")
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    if uv is not None:
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in uv]
    if normals is not None:
        lines += [f"vn {x:.5f} {y:.5f} {z:.5f}" for x, y, z in normals]
    if material:
        lines.append(f"usemtl {material}")
    f1 = faces + 1
    if uv is not None and normals is not None:
        fmt = lambda a: f"{a}/{a}/{a}"  # noqa: E731
    elif uv is not None:
        fmt = lambda a: f"{a}/{a}"  # noqa: E731
    elif normals is not None:
        fmt = lambda a: f"{a}//{a}"  # noqa: E731
    else:
        fmt = str
    groups = groups or [("mesh", np.arange(len(faces)))]
    for name, (_, idx) in zip(_unique(n for n, _ in groups), groups):
        lines.append(f"g {name}")
        lines += ["f " + " ".join(fmt(a) for a in f1[i]) for i in idx]
    atomic_write_text(path, "\n".join(lines) + "\n")
    if material:
        atomic_write_text(path.with_suffix(".mtl"), _mtl(material, color, textures))
    return path


def _gltf_samplers(tree: dict) -> None:
    """Give every texture of a glTF tree the REPEAT, mipmapped sampler (trimesh writes none)."""
    if tree.get("textures"):
        tree["samplers"] = [dict(SAMPLER)]
        for texture in tree["textures"]:
            texture["sampler"] = 0


def write_glb(path: str | os.PathLike, meshes) -> Path:
    """A GLB of named trimesh meshes (one glTF node and mesh each, names made safe), atomically."""
    import trimesh

    scene = trimesh.Scene()
    for mesh in meshes:
        name = safe_name(mesh.metadata.get("name", "garment"))
        scene.add_geometry(mesh, geom_name=name, node_name=name)
    return atomic_write_with(path, lambda tmp: scene.export(str(tmp), file_type="glb",
                                                            tree_postprocessor=_gltf_samplers))


def write_maps(folder: str | os.PathLike, material) -> dict[str, Path]:
    """diffuse.png, normal.png and roughness.png of ``material`` into ``folder`` (a material folder's
    names and encodings), atomically; returns {role: path}."""
    from PIL import Image

    folder = Path(folder)
    paths = {}
    for role, pixels in material_pixels(material).items():
        image = Image.fromarray(pixels)
        paths[role] = atomic_write_with(folder / MAP_FILES[role], lambda tmp, im=image: im.save(tmp, format="PNG"))
    return paths


def write_outfit(results, out: str | os.PathLike, *, body=True) -> dict[str, Path]:
    """An outfit: DIR/outfit.glb (every layer, named; the body node when ``body``) and DIR/<garment>/...
    for each layer (folders named by :func:`safe_name`)."""
    out = Path(out)
    meshes = [garment_trimesh(r, color=LAYER_COLORS[i % len(LAYER_COLORS)]) for i, r in enumerate(results)]
    b = results[0].body if body and results else None
    paths = {"glb": write_glb(out / "outfit.glb", meshes + ([body_trimesh(b)] if b is not None else []))}
    for name, r in zip(_unique(r.garment.name for r in results), results):
        paths[r.garment.name] = write_garment(r, out / name, body=False)["glb"]
    if b is not None:
        paths["body"] = write_obj(out / "body.obj", np.asarray(b.vertices), np.asarray(b.faces))
    return paths


def stats_json(result, extra: dict | None = None) -> str:
    """stats.json of a draped garment (a ``DrapeResult``): the gates, the config used, the garment's panels,
    then ``extra`` (a batch's cache key, say)."""
    payload = {"garment": result.garment.name, **result.stats.to_dict(), "config": result.config.hashable(),
               "panels": list(result.garment.panel_names), "layers": list(result.layers), **(extra or {})}
    return json.dumps(payload, indent=2, sort_keys=False)


def write_garment(result, out: str | os.PathLike, *, body=True, material=None,
                  tile_cm: float | None = None, stats: dict | None = None) -> dict[str, Path]:
    """Write DIR/garment.glb, garment.obj + garment.mtl, stats.json; with ``material`` (a
    ``MaterialMaps`` or a material folder) also diffuse.png, normal.png, roughness.png; with ``body``
    (and a body on the result) the GLB's ``body`` node and body.obj. ``tile_cm``: fabric per texture
    tile (None: the material's own, ``MaterialMaps.tile_cm``). ``stats``: more fields for stats.json, written last, once
    (a reader that finds stats.json finds the other files complete).

    Returns the paths by name: glb, obj, mtl, stats (, diffuse, normal, roughness) (, body)."""
    material = None if material is None else as_material(material)  # a folder is read once
    if tile_cm is None and material is not None:
        tile_cm = material.tile_cm
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mesh = garment_trimesh(result, material=material, tile_cm=tile_cm)
    has_body = body and result.body is not None
    glb = write_glb(out / "garment.glb", [mesh] + ([body_trimesh(result.body)] if has_body else []))
    maps = {} if material is None else write_maps(out, material)
    g = result.garment
    groups = [(name, np.nonzero(g.face_panel == i)[0]) for i, name in enumerate(g.panel_names)]
    obj = write_obj(out / "garment.obj", result.vertices, g.faces, uv=np.asarray(mesh.visual.uv),
                    normals=np.asarray(mesh.vertex_normals), groups=groups, material=FABRIC,
                    textures={role: p.name for role, p in maps.items()} or None)
    paths = {"glb": glb, "obj": obj, "mtl": obj.with_suffix(".mtl"), **maps}
    if has_body:
        paths["body"] = write_obj(out / "body.obj", np.asarray(result.body.vertices), np.asarray(result.body.faces))
    paths["stats"] = atomic_write_text(out / "stats.json", stats_json(result, stats) + "\n")
    return paths
