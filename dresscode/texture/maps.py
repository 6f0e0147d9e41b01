"""PBR map sets: the ``MaterialMaps`` container and the pure array functions on normal/height maps.

Conventions (every map set of the project, procedural, ingested or generated):
- ``diffuse``  (H, W, 3) float32, sRGB-encoded values in [0, 1] (what a PNG stores).
- ``normal``   (H, W, 3) float32 unit tangent-space vectors, OpenGL convention: +X right, +Y UP
  (towards row 0), +Z out of the surface. glTF and pyrender read ``2 * rgb - 1`` without a flip;
  DirectX maps (``*_NormalDX``) store -Y: ``normal_dx_to_gl`` flips the green channel.
- ``roughness`` (H, W) float32 in [0, 1], linear.
- ``height``   (H, W) float32 in [0, 1] or None (generated sets recover it by Poisson integration).

Every derivative wraps around (``np.roll``): a tileable height map gives a tileable normal map.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from dresscode.errors import DressCodeError


class TextureError(DressCodeError, ValueError):
    """Bad texture input: wrong map shape, a missing map file, an unknown material family."""


# The fabric one pixel of a map covers. The procedural library draws its threads 2-6 px wide and its
# prints in pixels, whatever the map's size, and the texture model learned that scale: a 512 px map
# is 25 cm of fabric (threads of 0.1-0.3 mm), a 256 px one 12.5 cm of the same fabric. So the tile's
# size on the garment follows the map's pixels, and a smaller map repeats more, at the same scale.
CM_PER_PX = 25.0 / 512

MAP_CHANNELS = {"diffuse": 3, "normal": 3, "roughness": 1, "height": 1}
ARRAY_CHANNELS = 8   # diffuse(3) normal(3) roughness(1) height(1): the training pool layout


@dataclass
class MaterialMaps:
    """One tileable PBR material: the maps plus what it is (the caption and its labels)."""

    diffuse: np.ndarray                    # (H, W, 3) float32 sRGB [0, 1]
    normal: np.ndarray                     # (H, W, 3) float32 unit, OpenGL Y+
    roughness: np.ndarray                  # (H, W) float32 [0, 1]
    height: np.ndarray | None = None       # (H, W) float32 [0, 1]
    caption: str = ""
    family: str = ""                       # a FAMILIES key ("twill") or "" when unknown (ingested)
    colour: str = ""                       # the primary PALETTE colour name or ""
    meta: dict = field(default_factory=dict)   # seed, secondary colours, source file ...

    def __post_init__(self):
        h, w = self.diffuse.shape[:2]
        checks = {"diffuse": (self.diffuse, (h, w, 3)), "normal": (self.normal, (h, w, 3)),
                  "roughness": (self.roughness, (h, w))}
        if self.height is not None:
            checks["height"] = (self.height, (h, w))
        for name, (array, shape) in checks.items():
            if array.shape != shape:
                raise TextureError(f"material {self.caption!r}: {name} map has shape {array.shape}, expected {shape}")

    @property
    def size(self) -> tuple[int, int]:
        return self.diffuse.shape[:2]

    @property
    def tile_cm(self) -> float:
        """Fabric (cm) one tile covers across: ``meta["tile_cm"]`` where the source says (a scanned
        material), else the map's width at ``CM_PER_PX``."""
        given = self.meta.get("tile_cm") if isinstance(self.meta, dict) else None
        return float(given) if given else self.size[1] * CM_PER_PX

    def to_array(self) -> np.ndarray:
        """(8, H, W) float32: diffuse, normal, roughness, height (recovered from the normal if absent)."""
        height = self.height if self.height is not None else height_from_normal(self.normal)
        return np.concatenate([self.diffuse.transpose(2, 0, 1), self.normal.transpose(2, 0, 1),
                               self.roughness[None], height[None]], axis=0).astype(np.float32)

    @classmethod
    def from_array(cls, array: np.ndarray, **labels) -> MaterialMaps:
        """Inverse of ``to_array`` (the normal is renormalised; values are clipped to their ranges)."""
        array = np.asarray(array, dtype=np.float32)
        if array.ndim != 3 or array.shape[0] not in (7, 8):
            raise TextureError(f"a material array is (7|8, H, W), got {array.shape}")
        height = np.clip(array[7], 0, 1) if array.shape[0] == 8 else None
        return cls(np.clip(array[:3].transpose(1, 2, 0), 0, 1), unit_normals(array[3:6].transpose(1, 2, 0)),
                   np.clip(array[6], 0, 1), height, **labels)

    def rolled(self, dy: int, dx: int) -> MaterialMaps:
        """The same tileable material, shifted with wrap-around (still tileable)."""
        def roll(a):
            return None if a is None else np.roll(a, (dy, dx), axis=(0, 1))
        return replace(self, diffuse=roll(self.diffuse), normal=roll(self.normal),
                       roughness=roll(self.roughness), height=roll(self.height))


# ---------------------------------------------------------------------------------------------
# normals


def unit_normals(normal: np.ndarray) -> np.ndarray:
    """(..., 3) -> unit vectors (a zero vector becomes +Z)."""
    normal = np.asarray(normal, dtype=np.float32)
    length = np.linalg.norm(normal, axis=-1, keepdims=True)
    flat = length[..., 0] < 1e-8
    out = normal / np.maximum(length, 1e-8)
    out[flat] = (0.0, 0.0, 1.0)
    return out


def normal_from_height(height: np.ndarray, *, strength: float = 1.0) -> np.ndarray:
    """(H, W) height (in pixel units after ``strength``) -> (H, W, 3) unit OpenGL normals.

    Central differences WITH wrap-around. Rows grow downwards, +Y points up, so
    n = normalize(-dh/dx, +dh/drow, 1): the upper flank of a bump faces up (green > 0.5).
    """
    h = np.asarray(height, dtype=np.float64) * strength
    dx = 0.5 * (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1))     # (H, W) dh / dcolumn
    drow = 0.5 * (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0))   # (H, W) dh / drow
    n = np.stack([-dx, drow, np.ones_like(h)], axis=-1)             # (H, W, 3)
    return unit_normals(n)


def height_from_normal(normal: np.ndarray) -> np.ndarray:
    """(H, W, 3) OpenGL normals -> (H, W) height in [0, 1] by Poisson integration on the torus.

    The gradient field (dh/dx = -nx/nz, dh/drow = ny/nz) is integrated in the Fourier domain with
    the eigenvalues of the same wrapping central differences (Frankot-Chellappa): exact for a
    tileable map, and tileable by construction.
    """
    n = unit_normals(normal).astype(np.float64)
    nz = np.maximum(n[..., 2], 0.05)
    gx, grow = -n[..., 0] / nz, n[..., 1] / nz
    rows, cols = gx.shape
    wx = 2 * np.pi * np.fft.fftfreq(cols)[None, :]                 # (1, W) radians per pixel
    wy = 2 * np.pi * np.fft.fftfreq(rows)[:, None]                 # (H, 1)
    sx, sy = 1j * np.sin(wx), 1j * np.sin(wy)                      # central-difference eigenvalues
    denom = np.abs(sx) ** 2 + np.abs(sy) ** 2
    denom[denom < 1e-12] = np.inf                                  # DC and Nyquist: no information
    spectrum = (np.conj(sx) * np.fft.fft2(gx) + np.conj(sy) * np.fft.fft2(grow)) / denom
    h = np.real(np.fft.ifft2(spectrum))
    span = h.max() - h.min()
    return ((h - h.min()) / span if span > 1e-9 else np.full_like(h, 0.5)).astype(np.float32)


def encode_normal(normal: np.ndarray) -> np.ndarray:
    """Unit vectors -> the [0, 1] RGB a normal-map PNG stores (0.5 + 0.5 n)."""
    return np.clip(0.5 + 0.5 * np.asarray(normal, dtype=np.float32), 0.0, 1.0)


QUANTISED_UNIT_TOLERANCE = 0.01   # |length - 1| an 8-bit normal can show (sqrt(3) / 255) plus margin


def decode_normal(rgb: np.ndarray) -> np.ndarray:
    """[0, 1] RGB of an OpenGL normal map -> unit vectors.

    Vectors already unit within 8-bit quantisation are kept as stored, so that decoding and
    re-encoding a PNG gives back the same bytes (an edit keeps unmasked pixels bit for bit);
    the others (16-bit, resampled or badly made maps) are renormalised.
    """
    n = 2.0 * np.asarray(rgb, dtype=np.float32)[..., :3] - 1.0
    length = np.linalg.norm(n, axis=-1)
    off = np.abs(length - 1.0) > QUANTISED_UNIT_TOLERANCE
    if off.any():
        n[off] = unit_normals(n[off])
    return n


def normal_dx_to_gl(normal_rgb: np.ndarray) -> np.ndarray:
    """A DirectX (Y-) normal map's RGB -> OpenGL (Y+) RGB: flip the green channel."""
    out = np.array(normal_rgb, dtype=np.float32, copy=True)
    out[..., 1] = 1.0 - out[..., 1]
    return out


# ---------------------------------------------------------------------------------------------
# previews


def shade(material: MaterialMaps, *, light=(-0.5, 0.6, 0.65)) -> np.ndarray:
    """(H, W, 3) a quick lit view: Lambert + a roughness-dependent Blinn highlight, sRGB out."""
    light = np.asarray(light, dtype=np.float32)
    light /= np.linalg.norm(light)
    n = material.normal
    albedo = np.power(np.clip(material.diffuse, 0, 1), 2.2)        # sRGB -> linear
    lambert = np.clip((n * light).sum(-1, keepdims=True), 0, 1)
    half = light + np.array([0, 0, 1], dtype=np.float32)
    half /= np.linalg.norm(half)
    shininess = 2.0 / np.maximum(material.roughness[..., None] ** 4, 1e-3)
    spec = np.power(np.clip((n * half).sum(-1, keepdims=True), 0, 1), np.minimum(shininess, 400.0))
    spec *= 0.25 * (1.0 - material.roughness[..., None]) ** 2
    linear = albedo * (0.15 + 0.85 * lambert) + spec
    return np.power(np.clip(linear, 0, 1), 1 / 2.2).astype(np.float32)


def tile(image: np.ndarray, repeats: int = 3) -> np.ndarray:
    """(H, W[, C]) -> (repeats H, repeats W[, C]): seams show here when a map is not tileable."""
    reps = (repeats, repeats) + (1,) * (image.ndim - 2)
    return np.tile(image, reps)


def preview_sheet(material: MaterialMaps, *, repeats: int = 3, panel: int = 384) -> np.ndarray:
    """(panel, 4 panel, 3) uint8: diffuse | normal | roughness | lit, each tiled ``repeats`` x ``repeats``."""
    from PIL import Image

    maps = [material.diffuse, encode_normal(material.normal),
            np.repeat(material.roughness[..., None], 3, axis=-1), shade(material)]
    panels = []
    for m in maps:
        tiled = (np.clip(tile(m, repeats), 0, 1) * 255 + 0.5).astype(np.uint8)
        panels.append(np.asarray(Image.fromarray(tiled).resize((panel, panel), Image.Resampling.LANCZOS)))
    gap = np.full((panel, 6, 3), 255, dtype=np.uint8)
    return np.concatenate([x for p in panels for x in (p, gap)][:-1], axis=1)
