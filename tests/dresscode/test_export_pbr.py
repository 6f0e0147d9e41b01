"""Textured export: the GLB's glTF metallic-roughness material (white factor, three embedded maps,
REPEAT samplers), the OBJ + MTL + PNG maps, names that cannot inject records, and renders of the GLB
that show the texture's colours.

No simulation: the library t-shirt is meshed and "draped" where its flat panels were placed.
"""

from __future__ import annotations

import io
import json
import struct
from dataclasses import replace

import numpy as np
import pytest
import trimesh
from PIL import Image

from dresscode.drape.config import DrapeConfig
from dresscode.drape.export import BODY_NODE, DEFAULT_COLOR, SAMPLER, safe_name, write_garment, write_outfit
from dresscode.drape.mesh import mesh_pattern
from dresscode.drape.quality import DrapeStats
from dresscode.drape.run import DrapeResult
from dresscode.render import RenderConfig, Renderer, garment_meshes, render_mesh_views
from dresscode.render.scene import linear_to_srgb, srgb_to_linear
from dresscode.render.views import GLB_BODY_NODE
from dresscode.texture.export import read_image, write_material
from dresscode.texture.maps import MaterialMaps, TextureError, encode_normal
from dresscode.texture.procedural.materials import sample_material

HOSTILE = "g front\nmtllib /etc/passwd\nv 999 999 999"
SIZE = (256, 256)


@pytest.fixture(scope="module")
def flat_tee():
    """A DrapeResult of the library t-shirt at its flat 3D placement (particles = the placed panels)."""
    from dresscode.garments.library import templates_for
    from dresscode.garments.template import Template

    pattern = Template.from_spec(templates_for()["tshirt"], name="tshirt").sample(np.random.default_rng(0)).pattern
    config = DrapeConfig(edge_cm=4.0)
    garment = mesh_pattern(pattern, edge_cm=config.edge_cm, uv_tile_cm=config.uv_tile_cm)
    return DrapeResult(garment=garment, particles=garment.vertices_as_particles(), stats=DrapeStats(), config=config,
                       body=trimesh.creation.box(extents=(0.3, 1.6, 0.2)))  # a stand-in torso, taller than the tee


@pytest.fixture(scope="module")
def gingham():
    return sample_material(3, 128, family="gingham", colour="red")


@pytest.fixture(scope="module")
def renderer():
    with Renderer(RenderConfig(size=SIZE)) as r:
        yield r


def _gltf(path) -> tuple[dict, bytes]:
    """(JSON chunk, BIN chunk) of a GLB."""
    data = path.read_bytes()
    magic, version, _ = struct.unpack("<III", data[:12])
    assert magic == 0x46546C67 and version == 2
    jlen, jtype = struct.unpack("<II", data[12:20])
    blen, btype = struct.unpack("<II", data[20 + jlen:28 + jlen])
    assert jtype == 0x4E4F534A and btype == 0x004E4942
    return json.loads(data[20:20 + jlen]), data[28 + jlen:28 + jlen + blen]


def _image(gltf: dict, blob: bytes, texture_index: int) -> np.ndarray:
    """The embedded image a texture samples, decoded."""
    image = gltf["images"][gltf["textures"][texture_index]["source"]]
    assert "uri" not in image and image["mimeType"] == "image/png"
    view = gltf["bufferViews"][image["bufferView"]]
    start = view.get("byteOffset", 0)
    return np.asarray(Image.open(io.BytesIO(blob[start:start + view["byteLength"]])))


def _u8(a) -> np.ndarray:
    return (np.clip(a, 0, 1) * 255 + 0.5).astype(np.uint8)


# --- the GLB -------------------------------------------------------------------------------------

def test_glb_has_a_white_factor_and_three_embedded_maps_with_repeat_samplers(flat_tee, gingham, tmp_path):
    paths = write_garment(flat_tee, tmp_path, material=gingham)
    gltf, blob = _gltf(paths["glb"])
    assert [n["name"] for n in gltf["nodes"]] == ["tshirt", BODY_NODE] and GLB_BODY_NODE == BODY_NODE
    fabric = gltf["materials"][gltf["meshes"][0]["primitives"][0]["material"]]
    pbr = fabric["pbrMetallicRoughness"]
    assert pbr["baseColorFactor"] == [1.0, 1.0, 1.0, 1.0] and pbr["metallicFactor"] == 0.0
    assert pbr["roughnessFactor"] == 1.0 and fabric["doubleSided"]
    slots = {"diffuse": pbr["baseColorTexture"]["index"], "normal": fabric["normalTexture"]["index"],
             "mr": pbr["metallicRoughnessTexture"]["index"]}
    assert len(set(slots.values())) == 3
    for index in slots.values():
        assert gltf["samplers"][gltf["textures"][index]["sampler"]] == SAMPLER  # REPEAT both ways, mipmapped
    assert np.array_equal(_image(gltf, blob, slots["diffuse"]), _u8(gingham.diffuse))
    assert np.array_equal(_image(gltf, blob, slots["normal"]), _u8(encode_normal(gingham.normal)))  # OpenGL Y+ as is
    mr = _image(gltf, blob, slots["mr"])
    assert (mr[..., 0] == 255).all() and (mr[..., 2] == 0).all()  # occlusion 1 (unused), metallic 0
    assert np.array_equal(mr[..., 1], _u8(gingham.roughness))  # roughness in G
    body = gltf["meshes"][1]["primitives"][0]
    assert "TEXCOORD_0" not in body["attributes"] and "NORMAL" in body["attributes"]


def test_trimesh_reads_the_material_back_and_the_uvs_keep_the_tile_scale(flat_tee, gingham, tmp_path):
    write_garment(flat_tee, tmp_path / "as_meshed", material=gingham, body=False, tile_cm=flat_tee.config.uv_tile_cm)
    write_garment(flat_tee, tmp_path / "ten_cm", material=gingham, body=False, tile_cm=10.0)
    scene = trimesh.load(tmp_path / "as_meshed" / "garment.glb", force="scene", process=False)
    assert list(scene.geometry) == ["tshirt"]
    mesh = scene.geometry["tshirt"]
    material = mesh.visual.material
    assert np.array_equal(material.baseColorFactor, [255, 255, 255, 255])
    for image in (material.baseColorTexture, material.normalTexture, material.metallicRoughnessTexture):
        assert image is not None and image.size == gingham.size[::-1]
    g = flat_tee.garment
    assert np.allclose(mesh.visual.uv, g.uv, atol=1e-6)  # u, v = panel cm from the lower-left / uv_tile_cm
    ten = trimesh.load(tmp_path / "ten_cm" / "garment.glb", force="mesh", process=False)
    assert np.allclose(ten.visual.uv, g.uv * (flat_tee.config.uv_tile_cm / 10.0), atol=1e-5)
    panel = g.vertex_panel == 0
    span_cm = np.ptp(g.rest[panel], axis=0)
    assert np.allclose(np.ptp(ten.visual.uv[panel], axis=0), span_cm / 10.0, atol=1e-5)  # one tile per 10 cm


def test_a_map_has_one_fabric_scale_whatever_its_resolution(flat_tee, tmp_path):
    from dresscode.texture.maps import CM_PER_PX

    g, panel = flat_tee.garment, flat_tee.garment.vertex_panel == 0
    span_cm = np.ptp(g.rest[panel], axis=0)
    for size in (64, 128):  # twice the pixels: twice the fabric per tile, the same threads per cm
        maps = sample_material(3, size, family="gingham", colour="red")
        assert maps.tile_cm == pytest.approx(size * CM_PER_PX)
        write_garment(flat_tee, tmp_path / str(size), material=maps, body=False)
        uv = trimesh.load(tmp_path / str(size) / "garment.glb", force="mesh", process=False).visual.uv
        assert np.allclose(np.ptp(uv[panel], axis=0) * size, span_cm / CM_PER_PX, rtol=1e-5)  # pixels per cm fixed


def test_a_material_folder_is_accepted_and_its_maps_land_beside_the_obj(flat_tee, gingham, tmp_path):
    write_material(tmp_path / "mat", gingham, preview=False)
    paths = write_garment(flat_tee, tmp_path / "out", material=tmp_path / "mat", body=False)
    for role in ("diffuse", "normal", "roughness"):
        assert paths[role] == tmp_path / "out" / f"{role}.png"
        assert np.array_equal(read_image(paths[role]), read_image(tmp_path / "mat" / f"{role}.png"))
    mtl = paths["mtl"].read_text().splitlines()
    for line in ("Kd 1 1 1", "map_Kd diffuse.png", "norm normal.png", "map_Bump normal.png", "map_Pr roughness.png"):
        assert line in mtl, line
    obj = trimesh.load(paths["obj"], force="mesh", process=False)
    assert obj.visual.material.image is not None and len(obj.vertices) == flat_tee.garment.vertex_count
    with pytest.raises(TextureError, match="no such material folder"):
        write_garment(flat_tee, tmp_path / "none", material=tmp_path / "missing")
    with pytest.raises(TypeError, match="MaterialMaps or a material folder"):
        write_garment(flat_tee, tmp_path / "none", material=np.zeros((4, 4, 3)))


def test_outfit_glb_has_every_layer_and_the_body_node(flat_tee, tmp_path):
    paths = write_outfit([flat_tee], tmp_path)
    gltf, _ = _gltf(paths["glb"])
    assert [n["name"] for n in gltf["nodes"]] == ["tshirt", BODY_NODE]
    assert (tmp_path / "tshirt" / "garment.glb").is_file() and (tmp_path / "body.obj").is_file()


def test_untextured_export_keeps_the_default_colour_and_writes_no_maps(flat_tee, tmp_path):
    paths = write_garment(flat_tee, tmp_path, body=False)
    assert not {"diffuse", "normal", "roughness"} & set(paths)
    assert not list(tmp_path.glob("*.png"))
    gltf, _ = _gltf(paths["glb"])
    pbr = gltf["materials"][0]["pbrMetallicRoughness"]
    assert np.allclose(pbr["baseColorFactor"], DEFAULT_COLOR, atol=1 / 255) and "baseColorTexture" not in pbr
    assert "map_Kd" not in paths["mtl"].read_text()


# --- names ---------------------------------------------------------------------------------------

OBJ_RECORDS = ("#", "mtllib ", "v ", "vt ", "vn ", "usemtl ", "g ", "f ")
MTL_RECORDS = ("#", "newmtl ", "Ka ", "Kd ", "Ks ", "Ke ", "Ns ", "d ", "illum ", "Pr ", "Pm ", "map_Kd ", "norm ",
               "map_Bump ", "map_Pr ")


def test_a_hostile_name_cannot_inject_obj_or_mtl_records(flat_tee, gingham, tmp_path):
    g = flat_tee.garment
    names = (HOSTILE,) + g.panel_names[1:-1] + (HOSTILE,)  # two panels with the same hostile name
    hostile = replace(flat_tee, garment=replace(g, name=HOSTILE, panel_names=names))
    paths = write_garment(hostile, tmp_path / "one", material=gingham, body=False)
    lines = paths["obj"].read_text().splitlines()
    assert all(line.startswith(OBJ_RECORDS) for line in lines)
    assert [line for line in lines if line.startswith("mtllib")] == ["mtllib garment.mtl"]
    assert sum(line.startswith("v ") for line in lines) == g.vertex_count and "v 999 999 999" not in lines
    groups = [line[2:] for line in lines if line.startswith("g ")]
    assert len(groups) == len(set(groups)) == len(names) and all(safe_name(n) == n for n in groups)
    assert all(line.startswith(MTL_RECORDS) for line in paths["mtl"].read_text().splitlines())
    assert len(trimesh.load(paths["obj"], force="mesh", process=False).vertices) == g.vertex_count
    gltf, _ = _gltf(paths["glb"])
    assert gltf["nodes"][0]["name"] == safe_name(HOSTILE) == "g_front_mtllib_etc_passwd_v_999_999_999"
    outfit = write_outfit([replace(hostile, garment=replace(g, name="../../escape"))], tmp_path / "outfit", body=False)
    assert outfit["../../escape"].parent == tmp_path / "outfit" / "escape"
    assert safe_name("..") == "garment" and safe_name("") == "garment"


def test_a_file_reference_with_spaces_is_refused(tmp_path):
    from dresscode.drape.export import write_obj

    with pytest.raises(ValueError, match="file reference"):
        write_obj(tmp_path / "my garment.obj", np.zeros((3, 3)), np.array([[0, 1, 2]]), material="fabric")


# --- renders of the GLB --------------------------------------------------------------------------

def _linear(image: np.ndarray) -> np.ndarray:
    return (np.asarray(image, dtype=np.float64) / 255.0) ** 2.2  # pyrender writes linear ** (1 / 2.2)


def _front(renderer, meshes) -> tuple[np.ndarray, np.ndarray]:
    """(front view (H, W, 3) uint8, garment mask (H, W) bool) of ``meshes`` (the garment first).

    The mask leaves out the garment's outline: an outline pixel blends garment and background
    (supersampled, then averaged in sRGB), which no albedo bound covers."""
    image = renderer.render(meshes, views=("front",))["front"]
    mask = renderer.masks(meshes, views=("front",))["front"] == 0
    inner = mask.copy()
    inner[1:-1, 1:-1] &= mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2] & mask[1:-1, 2:]
    inner[[0, -1]] = inner[:, [0, -1]] = False
    return image, inner


GREY = 0.5  # linear albedo of the light probe: the rig lights a white albedo past 1.0 (clipped), not this


def _light_response(renderer, garment, mask) -> tuple[np.ndarray, np.ndarray]:
    """Per garment pixel (k, 3): the diffuse response D and the specular S of the rig on ``garment``'s
    geometry (its textures dropped). The shading is linear in the albedo, so albedo a renders as
    a D + S (until it clips): a black render gives S, a grey one GREY D + S."""
    flat = replace(garment, textures=None)
    grey, _ = _front(renderer, [replace(flat, base_color=tuple(linear_to_srgb([GREY] * 3)))])
    black, _ = _front(renderer, [replace(flat, base_color=(0.0, 0.0, 0.0))])
    assert grey.max() < 255  # nothing clipped: the response is linear
    return (_linear(grey)[mask] - _linear(black)[mask]) / GREY, _linear(black)[mask]


def test_render_of_the_glb_shows_the_texture_colours_under_the_light(flat_tee, gingham, renderer, tmp_path):
    """The rendered mean colour is the diffuse map's mean albedo under the rig's measured response.

    The texture is filtered while still sRGB-encoded (pyrender decodes after sampling) and decoding
    is convex: by Jensen's inequality the rendered mean albedo lies between the decoded mean of the
    sRGB values (all blurred) and the mean of the decoded values (none blurred). Beyond that
    bracket: the normal map tilts normals (mean cosine loss 1 - E[n_z]), the roughness map moves the
    specular (at most by its whole share S / (D + S)) and the output is 8-bit."""
    paths = write_garment(flat_tee, tmp_path, material=gingham, body=False)
    meshes = garment_meshes(paths["glb"])
    image, mask = _front(renderer, meshes)
    diffuse, specular = _light_response(renderer, replace(meshes[0], roughness=float(gingham.roughness.mean())), mask)
    rendered = _linear(image)[mask].mean(0)
    srgb = gingham.diffuse.reshape(-1, 3)
    blurred, sharp = srgb_to_linear(srgb.mean(0)), srgb_to_linear(srgb).mean(0)
    low, high = ((a * diffuse + specular).mean(0) for a in (blurred, sharp))
    slack = (1 - gingham.normal[..., 2].mean()) + (specular.mean(0) / (diffuse + specular).mean(0)).max() + 2 / 255
    assert mask.mean() > 0.2
    assert np.all(rendered >= low * (1 - slack)) and np.all(rendered <= high * (1 + slack)), (rendered, low, high)
    assert rendered[0] > 1.4 * rendered[1] and rendered[0] > 1.4 * rendered[2]  # red dominates
    spread = _linear(image)[mask].std(0).mean()
    assert spread > 0.05, spread  # checks, not a flat colour


def test_render_of_an_untextured_glb_is_the_default_blue(flat_tee, renderer, tmp_path):
    """The GLB's baseColorFactor is linear (glTF): it renders as DEFAULT_COLOR under the rig's
    response, within the 8-bit steps of the stored factor and of the three renders."""
    paths = write_garment(flat_tee, tmp_path, body=False)
    meshes = garment_meshes(paths["glb"])
    image, mask = _front(renderer, meshes)
    diffuse, specular = _light_response(renderer, meshes[0], mask)
    rendered = _linear(image)[mask].mean(0)
    expected = (np.asarray(DEFAULT_COLOR[:3]) * diffuse + specular).mean(0)
    darkest = image[mask].min() / 255.0
    slack = 0.5 / 255 / min(DEFAULT_COLOR[:3]) + 3 * 2.2 * 0.5 / 255 / darkest  # factor step; output steps
    assert np.allclose(rendered, expected, rtol=slack), (rendered, expected, slack)
    assert rendered[2] > rendered[1] > rendered[0]


def test_the_texture_stands_upright_and_the_normal_map_is_opengl_y_up(flat_tee, renderer, tmp_path):
    """A tile as tall as the front panel, red in its top half: the panel's top renders red. A normal
    map tilted towards +Y (the image's top) faces the key light above the camera: brighter than flat,
    and flat brighter than tilted towards -Y."""
    g = flat_tee.garment
    front = g.vertex_panel == g.panel_names.index("front")
    height_cm = float(np.ptp(g.rest[front, 1]))
    size = 32
    top_red = np.ones((size, size, 3), np.float32)
    top_red[: size // 2] = (0.8, 0.05, 0.05)

    def maps(tilt: float) -> MaterialMaps:
        normal = np.broadcast_to(np.array([0.0, np.sin(tilt), np.cos(tilt)], np.float32), (size, size, 3))
        return MaterialMaps(top_red, np.ascontiguousarray(normal), np.full((size, size), 0.8, np.float32))

    lit = {}
    for name, tilt in (("up", 0.5), ("flat", 0.0), ("down", -0.5)):
        write_garment(flat_tee, tmp_path / name, material=maps(tilt), body=False, tile_cm=height_cm)
        image, mask = _front(renderer, garment_meshes(tmp_path / name / "garment.glb"))
        lit[name] = _linear(image)[mask].mean()
        if name == "flat":
            rows = np.nonzero(mask[:, mask.shape[1] // 2])[0]  # the centre column: the front panel, neck to hem
            column = image[rows, mask.shape[1] // 2].astype(float)
            quarter = len(rows) // 4
            top, bottom = column[:quarter].mean(0), column[-quarter:].mean(0)
            assert top[0] > 2 * top[1] and bottom[1] > 0.8 * bottom[0], (top, bottom)
    assert lit["up"] > lit["flat"] > lit["down"], lit


def test_render_mesh_views_shows_the_glb_body_node_unless_given_a_body(flat_tee, gingham, tmp_path):
    paths = write_garment(flat_tee, tmp_path, material=gingham)
    assert [m.name for m in garment_meshes(paths["glb"])] == ["tshirt"]  # the body node is no garment
    views = ("front", "back", "side")
    own = render_mesh_views(paths["glb"], views=views, size=(96, 96))
    bare = render_mesh_views(paths["glb"], views=views, size=(96, 96), show_body=False)
    assert list(own) == list(views)
    assert not np.array_equal(own["front"], bare["front"])  # the exported body shows ...
    other = trimesh.creation.box(extents=(0.6, 1.6, 0.3))
    given = render_mesh_views(paths["glb"], other, views=("front",), size=(96, 96))
    assert not np.array_equal(given["front"], own["front"])  # ... unless a body is given
