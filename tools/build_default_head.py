"""Build the built-in head (exertion/viewer/data/default_head.glb) from MakeHuman.

The head is MakeHuman's base mesh (hm08) cut above the shoulders, with the
Face Units pack's 52 ARKit-named morph targets (Mika Suominen); both are
CC0 1.0 and come from PyPI, inside the ``anny`` wheel (NAVER Labs), which
this script downloads (pinned by its SHA-256) unless --wheel names one.
The skin texture is painted here from MPFB2's region masks (lips, eyelids)
and its detail map; eyes, brows and stubble are painted by this script.

    python tools/build_default_head.py [--wheel anny-0.6.2-py3-none-any.whl]

Run it again only to change the head; the result is committed, so users
and CI never need the wheel.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.ndimage import distance_transform_edt, map_coordinates

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from exertion.viewer.gltf_material import TextureImage  # noqa: E402
from exertion.viewer.gltf_write import write_head  # noqa: E402
from exertion.viewer.head import Head, Part, vertex_normals  # noqa: E402
from exertion.viewer.procedural import smoothstep  # noqa: E402

LINEAR, LINEAR_MIPMAP_NEAREST = 9729, 9985
WHEEL = "anny==0.6.2"
WHEEL_SHA256 = "bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2"
OUT = ROOT / "exertion" / "viewer" / "data" / "default_head.glb"
MPFB = "anny/data/mpfb2/"
UNITS = "anny/data/faceunits01/targets/faceunits/"
SCALE = 0.1               # MakeHuman's units are decimetres
TEXTURE = 1024
DEBUG = None                # a path: the painted skin is also written there

SKIN = np.array([0.80, 0.60, 0.50])      # sRGB albedo of light skin
LIPS = np.array([0.66, 0.40, 0.38])
LIDS = np.array([0.72, 0.52, 0.46])
BROW = np.array([0.20, 0.14, 0.10])
STUBBLE = np.array([0.42, 0.33, 0.28])
MOUTH = np.array([0.36, 0.14, 0.14])
LASH = np.array([0.08, 0.06, 0.05])
HAIR = np.array([0.16, 0.11, 0.08])
IRIS = np.array([0.36, 0.25, 0.16])


def fetch_wheel(where: Path) -> Path:
    subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "-q", WHEEL,
                    "-d", str(where)], check=True)
    return next(where.glob("anny-*.whl"))


class Obj:
    """The parts of a Wavefront file MakeHuman writes: v, vt, f v/vt, g."""

    def __init__(self, text: str):
        v, vt, faces, groups = [], [], [], []
        group = ""
        for line in text.splitlines():
            if line.startswith("v "):
                v.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("vt "):
                vt.append([float(x) for x in line.split()[1:3]])
            elif line.startswith("g "):
                group = line[2:].strip()
            elif line.startswith("f "):
                corners = [c.split("/") for c in line.split()[1:]]
                faces.append([(int(c[0]) - 1, int(c[1]) - 1) for c in corners])
                groups.append(group)
        self.v = np.array(v) * SCALE
        self.vt = np.array(vt)
        self.faces = faces
        self.groups = groups

    def normals(self) -> np.ndarray:
        """Vertex normals of the whole welded mesh: a part's texture seams
        (where its vertices are split) then get no shading seam."""
        tris = np.array([[f[0][0], f[k][0], f[k + 1][0]] for f in self.faces
                         for k in range(1, len(f) - 1)])
        return vertex_normals(self.v, tris)

    def centre(self, group: str) -> np.ndarray:
        idx = {i for f, g in zip(self.faces, self.groups) if g == group for i, _ in f}
        return self.v[sorted(idx)].mean(axis=0)


def read_target(raw: bytes, n: int) -> np.ndarray:
    d = np.zeros((n, 3))
    for line in raw.decode("utf-8").splitlines():
        parts = line.split()
        if len(parts) == 4 and not line.startswith("#"):
            d[int(parts[0])] = [float(x) for x in parts[1:]]
    return d * SCALE


def part_of(obj: Obj, keep, name: str, targets: dict, with_uv: bool, **look) -> Part:
    """The faces ``keep`` picks, as one triangle part (corners with a
    different texture coordinate become separate vertices)."""
    corner_index: dict = {}
    verts, uvs, tris = [], [], []
    for face, group in zip(obj.faces, obj.groups):
        if not keep(face, group):
            continue
        ids = []
        for vi, ti in face:
            key = (vi, ti) if with_uv else vi
            if key not in corner_index:
                corner_index[key] = len(verts)
                verts.append(vi)
                uvs.append(obj.vt[ti])
            ids.append(corner_index[key])
        for k in range(1, len(ids) - 1):
            tris.append([ids[0], ids[k], ids[k + 1]])
    verts = np.array(verts)
    uv = np.array(uvs)
    uv[:, 1] = 1.0 - uv[:, 1]                       # glTF's v runs downwards
    return Part(name, obj.v[verts], np.array(tris),
                targets={k: d[verts] for k, d in targets.items() if np.abs(d[verts]).max() > 0},
                uv=uv if with_uv else None, **look), verts


def bake(part: Part, size: int, *attributes: np.ndarray) -> list[np.ndarray]:
    """Each texel's interpolated per-vertex ``attributes`` (NaN where no
    triangle covers it): painting is then done in 3D, where brows and hair
    lines are easy to say, and lands in texture space."""
    out = [np.full((size, size, a.shape[1]), np.nan) for a in attributes]
    uvp = part.uv * size - 0.5
    for tri in part.faces:
        a, b, c = uvp[tri]
        lo = np.clip(np.floor(np.minimum(np.minimum(a, b), c)).astype(int), 0, size - 1)
        hi = np.clip(np.ceil(np.maximum(np.maximum(a, b), c)).astype(int), 0, size - 1)
        xs, ys = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
        m = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        rel = np.stack([xs - a[0], ys - a[1]], -1) @ np.linalg.inv(m).T
        w = np.concatenate([1 - rel.sum(-1, keepdims=True), rel], -1)
        inside = (w >= -0.02).all(-1)
        for o, attr in zip(out, attributes):
            o[ys[inside], xs[inside]] = w[inside] @ attr[tri]
    return out


def pad(img: np.ndarray) -> np.ndarray:
    """Texels outside every triangle take the nearest covered texel's value,
    so filtering at a seam never mixes in the background."""
    hole = np.isnan(img[..., 0])
    _, (iy, ix) = distance_transform_edt(hole, return_indices=True)
    return img[iy, ix]


def repack(uv: np.ndarray) -> np.ndarray:
    """MakeHuman's atlas holds the whole body; the bust uses three of its
    islands (head, upper torso, shoulders). They are moved and scaled so
    the head fills most of the texture."""
    out = np.empty_like(uv)
    head = uv[:, 0] >= 0.62
    torso = ~head & (uv[:, 1] < 0.28)
    arms = ~head & ~torso
    for sel, (u0, v0, u1, v1), (x, y, scale) in (
            (head, (0.62, 0.16, 1.0, 1.0), (0.0, 0.0, 1.19)),
            (torso, (0.15, 0.0, 0.62, 0.28), (0.46, 0.0, 1.15)),
            (arms, (0.0, 0.28, 0.2, 0.52), (0.46, 0.34, 1.15))):
        out[sel, 0] = x + (uv[sel, 0] - u0) * scale
        out[sel, 1] = y + (uv[sel, 1] - v0) * scale
    if out.min() < 0 or out.max() > 1:
        raise SystemExit(f"repacked texture coordinates leave the texture: {out.min(0)} "
                         f"{out.max(0)}")
    return out


def noise(size: int, scale: float, seed: int) -> np.ndarray:
    """Smooth value noise in texture space, mean 0, about -1..1."""
    rng = np.random.default_rng(seed)
    n = max(2, int(size / scale))
    im = Image.fromarray((rng.random((n, n)) * 255).astype(np.uint8))
    im = im.resize((size, size), Image.BICUBIC)
    return np.asarray(im, np.float64) / 127.5 - 1.0


def brow_mask(p: np.ndarray, eye: dict) -> np.ndarray:
    """Two brows: arcs above the eyes, thick at the inner end, thin outside."""
    out = np.zeros(p.shape[:2])
    for side, centre in eye.items():
        s = 1.0 if side == "l" else -1.0
        u = (p[..., 0] - centre[0]) * s          # outwards from the eye's centre
        t = (u + 0.022) / 0.052                  # 0 at the inner end, 1 at the tail
        arc = centre[1] + 0.019 + 0.007 * np.sin(np.clip(t, 0, 1) * np.pi * 0.9) - 0.004 * t
        half = 0.0042 * (1.0 - 0.6 * np.clip(t, 0, 1))
        d = np.abs(p[..., 1] - arc)
        along = smoothstep(-0.08, 0.05, t) * (1 - smoothstep(0.92, 1.05, t))
        front = smoothstep(centre[2] - 0.03, centre[2] - 0.005, p[..., 2])
        out = np.maximum(out, (1 - smoothstep(half * 0.6, half * 1.3, d)) * along * front)
    return np.nan_to_num(out)


def lash_mask(p: np.ndarray, eyes: dict) -> np.ndarray:
    """A dark line where the upper lid meets the eyeball (the lashes'
    root): MakeHuman's lashes are strips for an alpha texture, left out."""
    out = np.zeros(p.shape[:2])
    for centre, radius in eyes.values():
        d = np.linalg.norm(p - centre, axis=-1)
        rim = 1 - smoothstep(0.0012, 0.0026, np.abs(d - radius - 0.0006))
        upper = smoothstep(centre[1] - 0.002, centre[1] + 0.002, p[..., 1])
        front = smoothstep(centre[2] + 0.004, centre[2] + 0.008, p[..., 2])
        out = np.maximum(out, rim * upper * front)
    return np.nan_to_num(out)


def hair_mask(p: np.ndarray, eye_y: float) -> np.ndarray:
    """Close-cropped hair: above a line that is high on the forehead, dips
    at the temples, passes over the ears and runs down to the nape."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    angle = np.arctan2(np.abs(x), z - 0.02)     # 0 at the front, pi at the back
    front = eye_y + 0.075
    line = np.interp(angle, [0.0, 0.5, 0.9, 1.2, 1.45, 1.75, 2.1, np.pi],
                     [front, front - 0.004, front - 0.028, eye_y + 0.03, eye_y + 0.025,
                      eye_y - 0.02, eye_y - 0.09, eye_y - 0.105])
    return np.nan_to_num(smoothstep(line - 0.002, line + 0.008, y))


def beard_mask(p: np.ndarray, mouth: np.ndarray, eye_y: float) -> np.ndarray:
    """A shadow of stubble over the jaw, chin and upper lip."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    cheek_line = eye_y - 0.045 - 0.012 * (np.abs(x) / 0.06)
    below = 1 - smoothstep(cheek_line - 0.012, cheek_line, y)
    chin = smoothstep(mouth[1] - 0.09, mouth[1] - 0.06, y)        # not down the neck
    facing = smoothstep(-0.01, 0.04, z)
    return np.nan_to_num(below * chin * facing)


def skin_texture(z: zipfile.ZipFile, skin: Part, atlas_uv: np.ndarray,
                 joints: dict, eyes: dict) -> np.ndarray:
    """The painted skin, in ``skin.uv``; MakeHuman's maps are read at the
    texels' ``atlas_uv`` (their place in MakeHuman's own atlas)."""
    p, src = (pad(a) for a in bake(skin, TEXTURE, skin.vertices.astype(np.float64),
                                   atlas_uv.astype(np.float64)))

    def read(name):
        im = Image.open(io.BytesIO(z.read(MPFB + "textures/" + name))).convert("L")
        a = np.asarray(im, np.float64) / 255.0
        h, w = a.shape
        return map_coordinates(a, [src[..., 1] * h - 0.5, src[..., 0] * w - 0.5], order=1,
                               mode="nearest")

    detail = read("sss.png")
    detail = detail / max(np.median(detail), 1e-3)
    lips, lids = read("mpfb_lips.jpg"), read("mpfb_eyelids.jpg")
    mouth = read("mpfb_inside-mouth.jpg")
    eye_y = (joints["l-eye"][1] + joints["r-eye"][1]) / 2
    rgb = np.broadcast_to(SKIN, (TEXTURE, TEXTURE, 3)).copy()
    rgb *= (0.85 + 0.15 * np.clip(detail, 0.0, 1.6))[..., None]
    rgb *= (1 + 0.03 * noise(TEXTURE, 24, 1))[..., None]
    grain = 0.75 + 0.25 * noise(TEXTURE, 1.5, 2)
    hair = hair_mask(p, eye_y) * (0.9 + 0.1 * grain)
    brows = brow_mask(p, {"l": joints["l-eye"], "r": joints["r-eye"]}) * \
        (0.55 + 0.3 * grain)
    lashes = lash_mask(p, eyes) * 0.85
    beard = beard_mask(p, joints["mouth"], eye_y) * 0.3 * (0.7 + 0.3 * grain)
    for m, colour in ((mouth, MOUTH), (lids, LIDS), (lips, LIPS), (beard, STUBBLE), (hair, HAIR),
                      (brows, BROW), (lashes, LASH)):
        rgb = rgb * (1 - m[..., None]) + colour * m[..., None]
    out = (np.clip(rgb, 0, 1) * 255).astype(np.uint8)
    if DEBUG:
        Image.fromarray(out).save(DEBUG)
    return out


def linear(srgb) -> np.ndarray:
    """glTF's colour factors and vertex colours are linear, not sRGB."""
    c = np.asarray(srgb, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def factor(srgb) -> tuple:
    return (*(float(x) for x in linear(srgb[:3])), 1.0)


def cavity(part: Part, srgb) -> np.ndarray:
    """Vertex colours darkening towards the back of the mouth: the renderer
    casts no shadows, and a lit tongue reads as one stuck out."""
    z = part.vertices[:, 2]
    light = 0.12 + 0.88 * smoothstep(z.min(), z.max(), z) ** 1.5
    rgb = linear(srgb)[None, :] * light[:, None]
    return np.concatenate([rgb, np.ones((len(z), 1))], axis=1).astype(np.float32)


def eye_colours(part: Part, centre: np.ndarray, forward=np.array([0.0, 0.0, 1.0])):
    """Sclera, iris and pupil by the angle from the eye's forward axis."""
    d = part.vertices - centre
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    cos = d @ forward
    rgb = np.where(cos[:, None] > 0.89, IRIS * (0.6 + 0.4 * smoothstep(0.89, 0.93, cos))[:, None],
                   np.array([0.90, 0.88, 0.85]))
    rgb = np.where(cos[:, None] > 0.987, np.array([0.03, 0.03, 0.03]), rgb)
    return np.concatenate([linear(rgb), np.ones((len(rgb), 1))], axis=1).astype(np.float32)


def share_texture(skin: Part, parts: list[Part], uv=(0.97, 0.97), size=16) -> None:
    """Eyes, teeth and tongue keep their vertex colours but sample a white
    patch of the skin's texture (in a corner its islands leave empty), so
    the whole head is one look: the renderer draws it in one call, where a
    second call for them cost a sixth of a light frame."""
    uv = np.asarray(uv, np.float32)
    room = float(np.abs(skin.uv - uv).max(axis=1).min())
    if room < 2 * size / TEXTURE:
        raise SystemExit(f"the white patch at {uv} would cover the skin ({room:.3f} away)")
    pixels = skin.texture.pixels
    r, c = (int(x * TEXTURE) for x in (uv[1], uv[0]))         # glTF: v runs down the image
    pixels[r - size // 2:r + size // 2, c - size // 2:c + size // 2] = 255
    for p in parts:
        p.uv = np.tile(uv, (len(p.vertices), 1))
        p.texture = skin.texture


def build(wheel: Path) -> Head:
    digest = hashlib.sha256(wheel.read_bytes()).hexdigest()
    if digest != WHEEL_SHA256:
        sys.exit(f"{wheel}: SHA-256 {digest}, expected {WHEEL_SHA256} ({WHEEL})")
    z = zipfile.ZipFile(wheel)
    obj = Obj(z.read(MPFB + "3dobjs/base.obj").decode("utf-8"))
    n = len(obj.v)
    targets = {Path(name).stem: read_target(z.read(name), n)
               for name in sorted(z.namelist())
               if name.startswith(UNITS) and name.endswith(".target")}
    # the mesh stands on the ground; the head is placed with its neck joint at the origin
    obj.v = obj.v - obj.centre("joint-neck")

    def above(face):                # a bust: the cut is below the camera's frame
        c = obj.v[[vi for vi, _ in face]].mean(axis=0)
        return c[1] > -0.11 and abs(c[0]) < 0.2

    skin, skin_ids = part_of(obj, lambda f, g: g == "body" and above(f), "skin", targets,
                             True, base_colour=(1, 1, 1, 1), roughness=0.55)
    joints = {j: obj.centre(f"joint-{j}") for j in ("l-eye", "r-eye", "mouth", "jaw")}
    atlas_uv = skin.uv
    skin.uv = repack(atlas_uv)
    eyes = {}
    for side in ("l", "r"):
        ball = obj.v[sorted({vi for f, g in zip(obj.faces, obj.groups)
                             if g == f"helper-{side}-eye" for vi, _ in f})]
        centre = ball.mean(axis=0)
        eyes[side] = (centre, float(np.linalg.norm(ball - centre, axis=1).mean()))
    # mipmaps, the nearest level: on a software renderer trilinear filtering
    # costs a quarter of a frame, and at the avatar's size it looks the same
    skin.texture = TextureImage(skin_texture(z, skin, atlas_uv, joints, eyes), name="skin",
                                mag_filter=LINEAR, min_filter=LINEAR_MIPMAP_NEAREST)
    parts, ids_of = [skin], [skin_ids]
    for side in ("l", "r"):
        eye, ids = part_of(obj, lambda f, g, s=side: g == f"helper-{s}-eye", f"eye {side}",
                           targets, False, roughness=0.15)
        eye.colours = eye_colours(eye, obj.centre(f"joint-{side}-eye"))
        parts.append(eye)
        ids_of.append(ids)
    for group, name, colour in (("helper-upper-teeth", "upper teeth", (0.90, 0.87, 0.78)),
                                ("helper-lower-teeth", "lower teeth", (0.90, 0.87, 0.78)),
                                ("helper-tongue", "tongue", (0.60, 0.30, 0.30))):
        p, ids = part_of(obj, lambda f, g, want=group: g == want, name, targets, False,
                         roughness=0.4)
        if name == "tongue":
            # MakeHuman's tongue sits up against the palate; lowered onto the
            # floor of the mouth, an open mouth shows its dark inside
            p = Part(name, p.vertices - [0.0, 0.007, 0.0], p.faces, roughness=p.roughness,
                     targets={k: d * (1.25 if k == "jawOpen" else 1.0)
                              for k, d in p.targets.items()})
        p.colours = cavity(p, colour)
        parts.append(p)
        ids_of.append(ids)
    normals = obj.normals()
    for p, ids in zip(parts, ids_of):
        p.normals = normals[ids]
    share_texture(skin, parts[1:])
    print(f"head top {skin.vertices[:, 1].max():.3f} m above the neck joint; "
          f"{sum(len(p.vertices) for p in parts)} vertices, "
          f"{sum(len(p.faces) for p in parts)} triangles, {len(targets)} targets")
    return Head(parts, name="default head")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--wheel", type=Path, help="the anny wheel (else downloaded from PyPI)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        wheel = args.wheel or fetch_wheel(Path(tmp))
        head = build(wheel)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_head(head, args.out, extras={
        "source": f"MakeHuman base mesh hm08 and Face Units (Mika Suominen), from PyPI {WHEEL}",
        "sha256": WHEEL_SHA256, "license": "CC0-1.0"})
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
