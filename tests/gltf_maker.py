"""Small glTF/GLB files made with pygltflib for the loader's tests: a
face-on quad (z up to the camera) with a 2x2 texture whose quadrants are
red, green, blue and yellow, and a ``jawOpen`` target that moves the
lower edge down."""

from __future__ import annotations

import base64
import io
import json

import numpy as np
import pygltflib as g
from PIL import Image

QUAD = np.array([[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]],
                np.float32)
UV = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)     # glTF: v down
FACES = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
JAW = np.array([[0, -0.05, 0], [0, -0.05, 0], [0, -0.01, 0], [0, -0.01, 0]], np.float32)
# top-left red, top-right green, bottom-left blue, bottom-right yellow
COLOURS = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 0]]], np.uint8)


def image_bytes(pixels=COLOURS, fmt="PNG") -> bytes:
    out = io.BytesIO()
    Image.fromarray(pixels).save(out, format=fmt, **({"lossless": True} if fmt == "WEBP"
                                                     else {}))
    return out.getvalue()


class Maker:
    """Collects buffer views and accessors into one binary blob."""

    def __init__(self):
        self.blob = bytearray()
        self.views: list = []
        self.accessors: list = []

    def view(self, data: bytes, **kw) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        self.views.append(g.BufferView(buffer=0, byteOffset=len(self.blob),
                                       byteLength=len(data), **kw))
        self.blob += data
        return len(self.views) - 1

    def accessor(self, array: np.ndarray, type_: str, component: int | None = None,
                 normalized: bool = False, **kw) -> int:
        array = np.ascontiguousarray(array)
        component = component or {np.dtype(np.float32): 5126, np.dtype(np.uint32): 5125,
                                   np.dtype(np.uint16): 5123, np.dtype(np.uint8): 5121,
                                   np.dtype(np.int16): 5122,
                                   np.dtype(np.int8): 5120}[array.dtype]
        width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[type_]
        extra = {}
        if type_ == "VEC3" and array.dtype == np.float32:
            extra = {"min": array.reshape(-1, 3).min(0).tolist(),
                     "max": array.reshape(-1, 3).max(0).tolist()}
        self.accessors.append(g.Accessor(bufferView=self.view(array.tobytes()),
                                         componentType=component, normalized=normalized,
                                         count=array.size // width, type=type_, **extra, **kw))
        return len(self.accessors) - 1

    def gltf(self, **kw) -> g.GLTF2:
        out = g.GLTF2(asset=g.Asset(version="2.0"), accessors=self.accessors,
                      bufferViews=self.views, buffers=[g.Buffer(byteLength=len(self.blob))],
                      **kw)
        out.set_binary_blob(bytes(self.blob))
        return out


def textured_quad(path, *, image=None, image_uri=None, mime="image/png", alpha_mode=None,
                  cutoff=None, transform=None, sampler=None, required=None, base=None,
                  save_json=False, buffer_uri=None, normal_map=None, normal=None,
                  glow=None, material_ext=None):
    """The quad with its texture embedded (or at ``image_uri``); returns path.
    ``normal_map``: PNG bytes of a normal texture; ``normal``: one vertex
    normal for all four corners; ``glow``: (emissive factor, image bytes of its
    map or None); ``material_ext``: the material's extensions."""
    m = Maker()
    pos = m.accessor(QUAD, "VEC3")
    uv = m.accessor(UV, "VEC2")
    idx = m.accessor(FACES.ravel().astype(np.uint16), "SCALAR")
    jaw = m.accessor(JAW, "VEC3")
    if image_uri is not None:
        images = [g.Image(uri=image_uri)]
    else:
        images = [g.Image(bufferView=m.view(image or image_bytes()), mimeType=mime)]
    info = g.TextureInfo(index=0)
    if transform:
        info.extensions = {"KHR_texture_transform": transform}
    material = g.Material(pbrMetallicRoughness=g.PbrMetallicRoughness(
        baseColorTexture=info, baseColorFactor=base or [1, 1, 1, 1], metallicFactor=0.0,
        roughnessFactor=1.0), doubleSided=True)
    if alpha_mode:
        material.alphaMode = alpha_mode
        material.alphaCutoff = cutoff
    textures = [g.Texture(source=0, sampler=0)]
    if normal_map is not None:
        images.append(g.Image(bufferView=m.view(normal_map), mimeType="image/png"))
        textures.append(g.Texture(source=1, sampler=0))
        material.normalTexture = g.NormalMaterialTexture(index=1)
    if glow is not None:
        material.emissiveFactor = glow[0]
        if glow[1] is not None:
            images.append(g.Image(bufferView=m.view(glow[1]), mimeType=mime))
            textures.append(g.Texture(source=len(images) - 1, sampler=0))
            material.emissiveTexture = g.TextureInfo(index=len(textures) - 1)
    if material_ext:
        material.extensions = material_ext
    attributes = g.Attributes(POSITION=pos, TEXCOORD_0=uv)
    if normal is not None:
        attributes.NORMAL = m.accessor(np.tile(np.asarray(normal, np.float32), (4, 1)), "VEC3")
    prim = g.Primitive(attributes=attributes, indices=idx,
                       material=0, targets=[{"POSITION": jaw}])
    out = m.gltf(scenes=[g.Scene(nodes=[0])], scene=0, nodes=[g.Node(mesh=0, name="face")],
                 meshes=[g.Mesh(primitives=[prim], extras={"targetNames": ["jawOpen"]})],
                 materials=[material], textures=textures,
                 samplers=[g.Sampler(**(sampler or {"magFilter": 9728, "minFilter": 9728}))],
                 images=images, extensionsRequired=required or [],
                 extensionsUsed=sorted(set(required or []) | set(material_ext or ()) | (
                     {"KHR_texture_transform"} if transform else set())))
    if save_json or buffer_uri:
        blob = out.binary_blob()
        out.buffers[0].uri = buffer_uri or ("data:application/octet-stream;base64," +
                                            base64.b64encode(blob).decode())
        if buffer_uri and not any(c in buffer_uri for c in "/%:\\"):
            (path.parent / buffer_uri).write_bytes(blob)
        out._glb_data = None
        path.write_text(json.dumps(json.loads(out.gltf_to_json())))
    else:
        out.save_binary(str(path))
    return path
