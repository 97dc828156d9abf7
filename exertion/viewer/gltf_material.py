"""glTF materials and their images, as a Part's look.

Base colour (factor, texture with its sampler, texCoord and
KHR_texture_transform), alpha mode and cutoff, double-sidedness and
emissive colour. Images in PNG, JPEG or WebP (EXT_texture_webp), embedded,
beside a ``.gltf`` or in data URIs, decoded with Pillow after their size is
checked. Textures wider than MAX_SIDE are scaled down: a software renderer
samples a 2k texture no worse than an 8k one at a viewer's size.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from exertion.viewer.gltf_data import GltfData

MAX_SIDE = 2048              # texture pixels per side kept
MAX_PIXELS = 8192 * 8192     # an image larger than this is refused before decoding
REPEAT, CLAMP, MIRROR = 10497, 33071, 33648
_WRAPS = {REPEAT, CLAMP, MIRROR}
_MAG = {9728, 9729}                              # NEAREST, LINEAR
_MIN = _MAG | {9984, 9985, 9986, 9987}           # ... and the mipmapped ones


@dataclass(eq=False)
class TextureImage:
    """Decoded pixels (h, w, 3 or 4) uint8 and how they are sampled."""
    pixels: np.ndarray
    wrap_s: int = REPEAT
    wrap_t: int = REPEAT
    mag_filter: int | None = None
    min_filter: int | None = None
    name: str = ""

    @property
    def has_alpha(self) -> bool:
        return self.pixels.shape[2] == 4


@dataclass
class Look:
    base_colour: tuple = (0.8, 0.62, 0.52, 1.0)
    roughness: float = 0.7
    double_sided: bool = False
    texture: TextureImage | None = None
    tex_coord: int = 0
    uv_transform: np.ndarray | None = None    # 3x3, applied to (u, v, 1)
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    emissive: tuple = (0.0, 0.0, 0.0)
    normal_texture: TextureImage | None = None   # tangent-space, on the same coordinates
    normal_scale: float = 1.0


class Materials:
    """Materials and textures of one file, each decoded once."""

    def __init__(self, data: GltfData):
        self.d = data
        self._images: dict[int, np.ndarray | None] = {}
        self._textures: dict[int, TextureImage | None] = {}
        self.warnings: list[str] = []

    def look(self, index: int | None) -> Look:
        g = self.d.g
        if index is None:
            return Look()
        if not isinstance(index, int) or not 0 <= index < len(g.materials or []):
            raise self.d.fail(f"material {index} does not exist")
        m = g.materials[index]
        out = Look(double_sided=bool(m.doubleSided))
        pbr = m.pbrMetallicRoughness
        if pbr is not None:
            if pbr.baseColorFactor and len(pbr.baseColorFactor) == 4:
                out.base_colour = tuple(_unit(c, 1.0) for c in pbr.baseColorFactor)
            else:
                out.base_colour = (1.0, 1.0, 1.0, 1.0)
            if pbr.roughnessFactor is not None:
                out.roughness = _unit(pbr.roughnessFactor, out.roughness)
            info = pbr.baseColorTexture
            if info is not None and info.index is not None:
                out.texture = self.texture(info.index)
                out.tex_coord = int(info.texCoord or 0)
                out.uv_transform = uv_transform((info.extensions or {}).get(
                    "KHR_texture_transform"))
                tt = (info.extensions or {}).get("KHR_texture_transform") or {}
                if isinstance(tt.get("texCoord"), int):
                    out.tex_coord = tt["texCoord"]
        self._normal_map(m, out)
        mode = m.alphaMode or "OPAQUE"
        out.alpha_mode = mode if mode in ("OPAQUE", "MASK", "BLEND") else "OPAQUE"
        out.alpha_cutoff = _unit(m.alphaCutoff, 0.5) if m.alphaCutoff is not None else 0.5
        if m.emissiveFactor and len(m.emissiveFactor) == 3:
            strength = ((m.extensions or {}).get("KHR_materials_emissive_strength") or {}).get(
                "emissiveStrength", 1.0)
            s_ = _unit(strength, 1.0, hi=1e4)
            glow = np.array([_unit(c, 0.0) * s_ for c in m.emissiveFactor]) * self._glow_map(m)
            out.emissive = tuple(_unit(float(c), 0.0) for c in glow)
        return out

    def _glow_map(self, m) -> np.ndarray:
        """What an emissive texture makes of the emissive factor (glTF: their
        product), drawn as the map's mean colour: the shader glows evenly.
        Character creators (VRoid's MToon among them) write a factor of 1 with a
        mostly black map; the factor alone would draw the part pure white."""
        info = m.emissiveTexture
        if info is None or not isinstance(getattr(info, "index", None), int):
            return np.ones(3)
        tex = self.texture(info.index)
        if tex is None:
            self.warnings.append("an emissive map is not read: drawn without its glow")
            return np.zeros(3)
        return tex.pixels[..., :3].reshape(-1, 3).mean(0) / 255.0

    def _normal_map(self, m, out: Look) -> None:
        """The normal map, where it shares the base colour's texture
        coordinates (or there is no base colour texture): one set of
        coordinates per part."""
        info = m.normalTexture
        if info is None or not isinstance(info.index, int):
            return
        coord = int(info.texCoord or 0)
        if out.texture is not None and (coord != out.tex_coord or out.uv_transform is not None):
            self.warnings.append("a normal map on other texture coordinates is not drawn")
            return
        out.normal_texture = self.texture(info.index)
        if out.normal_texture is None:
            return
        out.tex_coord = coord
        scale = info.scale if isinstance(info.scale, (int, float)) else 1.0
        out.normal_scale = float(np.clip(scale, -10.0, 10.0))

    def texture(self, index: int) -> TextureImage | None:
        if index in self._textures:
            return self._textures[index]
        g = self.d.g
        if not isinstance(index, int) or not 0 <= index < len(g.textures or []):
            raise self.d.fail(f"texture {index} does not exist")
        t = g.textures[index]
        ext = t.extensions or {}
        source = t.source
        if "EXT_texture_webp" in ext:
            source = ext["EXT_texture_webp"].get("source", source)
        if source is None:
            unknown = ", ".join(sorted(ext)) or "no image"
            self.warnings.append(f"texture {index}: {unknown} is not read; drawn untextured")
            self._textures[index] = None
            return None
        pixels = self.image(source)
        tex = None
        if pixels is not None:
            s = g.samplers[t.sampler] if isinstance(t.sampler, int) and \
                0 <= t.sampler < len(g.samplers or []) else None
            def pick(value, allowed, default):
                return value if value in allowed else default    # a stranger's enums
            tex = TextureImage(pixels,
                               wrap_s=pick(s.wrapS if s else None, _WRAPS, REPEAT),
                               wrap_t=pick(s.wrapT if s else None, _WRAPS, REPEAT),
                               mag_filter=pick(s.magFilter if s else None, _MAG, None),
                               min_filter=pick(s.minFilter if s else None, _MIN, None),
                               name=f"texture {index}")
        self._textures[index] = tex
        return tex

    def image(self, index: int) -> np.ndarray | None:
        from PIL import Image, UnidentifiedImageError

        if index in self._images:
            return self._images[index]
        g = self.d.g
        if not isinstance(index, int) or not 0 <= index < len(g.images or []):
            raise self.d.fail(f"image {index} does not exist")
        im = g.images[index]
        if im.bufferView is not None:
            raw = self.d.view(im.bufferView)
        elif im.uri:
            raw = self.d.uri_bytes(im.uri, f"image {index}")
        else:
            raise self.d.fail(f"image {index} has neither a buffer view nor a URI")
        try:
            with Image.open(io.BytesIO(raw)) as pic:
                w, h = pic.size
                if w * h > MAX_PIXELS or w <= 0 or h <= 0:
                    raise self.d.fail(f"image {index} is {w}x{h} pixels: too large to read")
                pic.draft("RGB", (MAX_SIDE, MAX_SIDE))      # JPEG: decode at a smaller scale
                rgba = pic.mode in ("RGBA", "LA", "PA") or "transparency" in pic.info
                pic = pic.convert("RGBA" if rgba else "RGB")
                if max(pic.size) > MAX_SIDE:
                    k = MAX_SIDE / max(pic.size)
                    pic = pic.resize((max(1, round(pic.size[0] * k)),
                                      max(1, round(pic.size[1] * k))), Image.LANCZOS)
                pixels = np.asarray(pic, dtype=np.uint8).copy()
        except (UnidentifiedImageError, OSError, ValueError, SyntaxError,
                Image.DecompressionBombError) as e:
            raise self.d.fail(f"image {index} ({im.mimeType or im.uri or 'embedded'}) does "
                              f"not decode ({str(e)[:80]})") from None
        if rgba and pixels[..., 3].min() == 255:
            pixels = pixels[..., :3].copy()               # opaque after all
        self._images[index] = pixels
        return pixels


def uv_transform(t: dict | None) -> np.ndarray | None:
    """KHR_texture_transform as a 3x3 matrix on (u, v, 1): T * R * S."""
    if not isinstance(t, dict):
        return None
    try:
        ox, oy = (float(x) for x in t.get("offset", (0.0, 0.0)))
        sx, sy = (float(x) for x in t.get("scale", (1.0, 1.0)))
        r = float(t.get("rotation", 0.0))
    except (TypeError, ValueError):
        return None
    c, s = np.cos(r), np.sin(r)
    translation = np.array([[1, 0, ox], [0, 1, oy], [0, 0, 1]], float)
    rotation = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]], float)
    scale = np.diag([sx, sy, 1.0])
    return translation @ rotation @ scale


def _unit(x, default: float, hi: float = 1.0) -> float:
    """A material factor on 0..hi; one that is no finite number (NaN,
    infinity, text) is the glTF default."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return default
    return float(np.clip(v, 0.0, hi)) if np.isfinite(v) else default
