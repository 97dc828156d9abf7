"""A glTF file's bytes, buffer views and accessors, read safely.

Avatars come from strangers: external URIs resolve only inside the file's
own folder; every count, offset and size is checked against the file
before anything is allocated. Buffer views compressed with
EXT_meshopt_compression are decoded (PyPI ``meshopt``), accessors of
KHR_mesh_quantization (normalized integers) are scaled, sparse accessors
are applied. Every problem is a HeadError naming the file.
"""

from __future__ import annotations

import base64
import binascii
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from exertion.viewer.head import HeadError

DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
          5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
MAX_ELEMENTS = 20_000_000      # an accessor's elements: checked before allocating
MAX_DECODED = 1 << 28          # bytes one compressed buffer view may expand to


class GltfData:
    """Bytes of a loaded pygltflib GLTF2, by buffer, view and accessor."""

    def __init__(self, gltf, path: Path):
        self.g = gltf
        self.path = path
        self._buffers: dict[int, bytes] = {}
        self._views: dict[int, bytes] = {}

    def fail(self, what: str) -> HeadError:
        return HeadError(f"{self.path}: {what}")

    # -- files and buffers ------------------------------------------------
    def local(self, uri: str, what: str = "buffer") -> Path:
        """A file next to the model: no absolute paths, no '..' out of its
        folder, no URLs (a model from a stranger must not read other files)."""
        folder = self.path.parent.resolve()
        plain = unquote(uri)
        if "://" in uri or uri.lower().startswith(("file:", "http:", "https:", "ftp:")) or \
                Path(plain).is_absolute() or plain.startswith(("/", "\\")):
            raise self.fail(f"{what} URI {uri[:80]!r} is not a file beside the model: refused")
        target = (folder / plain).resolve()
        if folder not in target.parents:
            raise self.fail(f"{what} URI {uri[:80]!r} leaves the model's folder: refused")
        if not target.is_file():
            raise self.fail(f"{what} file {uri[:80]} not found beside the model")
        return target

    def uri_bytes(self, uri: str, what: str) -> bytes:
        if uri.startswith("data:"):
            try:
                return base64.b64decode(uri.split(",", 1)[1], validate=False)
            except (IndexError, ValueError, binascii.Error):
                raise self.fail(f"{what}: a data URI that does not decode") from None
        return self.local(uri, what).read_bytes()

    def buffer(self, index: int) -> bytes:
        if index in self._buffers:
            return self._buffers[index]
        buffers = self.g.buffers or []
        if not isinstance(index, int) or not 0 <= index < len(buffers):
            raise self.fail(f"buffer {index} does not exist")
        buf = buffers[index]
        if buf.uri is None:
            data = self.g.binary_blob() if index == 0 else None
            if data is None:
                data = b""          # e.g. EXT_meshopt_compression's fallback buffer
        else:
            data = self.uri_bytes(buf.uri, f"buffer {index}")
        self._buffers[index] = data
        return data

    def view(self, index: int) -> bytes:
        """A buffer view's bytes (decoded when meshopt-compressed)."""
        if index in self._views:
            return self._views[index]
        views = self.g.bufferViews or []
        if not isinstance(index, int) or not 0 <= index < len(views):
            raise self.fail(f"buffer view {index} does not exist")
        v = views[index]
        ext = (v.extensions or {}).get("EXT_meshopt_compression") or \
            (v.extensions or {}).get("KHR_meshopt_compression")
        if ext:
            data = self._meshopt(index, ext)
        else:
            data = self._slice(self.buffer(v.buffer), v.byteOffset or 0, v.byteLength,
                               f"buffer view {index}")
        self._views[index] = data
        return data

    def _slice(self, data: bytes, offset, length, what: str) -> bytes:
        if not isinstance(offset, int) or not isinstance(length, int) or offset < 0 or \
                length < 0:
            raise self.fail(f"{what}: offset {offset!r} / length {length!r} not valid")
        if offset + length > len(data):
            raise self.fail(f"{what} reaches past the end of its buffer ({offset + length} > "
                            f"{len(data)} bytes): truncated file?")
        return data[offset:offset + length]

    def _meshopt(self, index: int, ext: dict) -> bytes:
        import meshopt

        try:
            count, stride = int(ext["count"]), int(ext["byteStride"])
            mode, filt = ext.get("mode", "ATTRIBUTES"), ext.get("filter", "NONE")
            src = self._slice(self.buffer(int(ext["buffer"])), int(ext.get("byteOffset", 0)),
                              int(ext["byteLength"]), f"buffer view {index} (meshopt)")
        except (KeyError, TypeError, ValueError):
            raise self.fail(f"buffer view {index}: EXT_meshopt_compression without count, "
                            "byteStride or byteLength") from None
        # meshopt shrinks data at most ~64-fold (a 2-bit header per 16 bytes): a
        # claim of more is a lie about the size, refused before allocating it
        if count <= 0 or stride <= 0 or count * stride > min(MAX_DECODED,
                                                            128 * len(src) + 4096):
            raise self.fail(f"buffer view {index}: meshopt count {count} x stride {stride} "
                            f"is not a size {len(src)} compressed bytes decode to")
        if mode not in ("ATTRIBUTES", "TRIANGLES", "INDICES") or \
                filt not in (None, "NONE", "OCTAHEDRAL", "QUATERNION", "EXPONENTIAL", "COLOR"):
            raise self.fail(f"buffer view {index}: meshopt mode {mode!r} / filter {filt!r} "
                            "unknown")
        try:
            out = meshopt.decode_gltf_buffer(src, count, stride, mode, filt)
        except (ValueError, RuntimeError, TypeError) as e:
            raise self.fail(f"buffer view {index}: meshopt data does not decode "
                            f"({str(e)[:80]})") from None
        data = np.ascontiguousarray(out).view(np.uint8).tobytes()
        if len(data) != count * stride:
            raise self.fail(f"buffer view {index}: meshopt decoded {len(data)} bytes, "
                            f"expected {count * stride}")
        return data

    # -- accessors --------------------------------------------------------
    def accessor(self, index: int, limit: int | None = None) -> np.ndarray:
        """(count, width) array: float64 for floats and normalized integers,
        else the integer type. ``limit``: most elements expected."""
        accessors = self.g.accessors or []
        if not isinstance(index, int) or not 0 <= index < len(accessors):
            raise self.fail(f"accessor {index} does not exist")
        acc = accessors[index]
        if acc.type not in WIDTH or acc.componentType not in DTYPES:
            raise self.fail(f"accessor {index}: type {acc.type!r} / component "
                            f"{acc.componentType!r} not known")
        width = WIDTH[acc.type]
        dtype = np.dtype(DTYPES[acc.componentType]).newbyteorder("<")
        top = MAX_ELEMENTS if limit is None else min(limit, MAX_ELEMENTS)
        if not isinstance(acc.count, int) or not 0 < acc.count <= top:
            raise self.fail(f"accessor {index} has {acc.count!r} elements (1 to {top} read)")
        floats = dtype.kind == "f" or acc.normalized
        # the file's bytes first (checked against its size), then the array
        dense = self._dense(index, acc, dtype, width) if acc.bufferView is not None else None
        out = np.zeros((acc.count, width), dtype=np.float64 if floats else dtype)
        if dense is not None:
            out[:] = dense
        if acc.sparse is not None:
            self._sparse(index, acc, dtype, width, out)
        if acc.normalized and dtype.kind in "iu":
            out = out / np.iinfo(dtype).max
            if dtype.kind == "i":
                out = np.maximum(out, -1.0)
        if floats and not np.all(np.isfinite(out)):
            raise self.fail(f"accessor {index} holds values that are not finite numbers")
        return out

    def _dense(self, index, acc, dtype, width) -> np.ndarray:
        view = self.g.bufferViews[acc.bufferView] if isinstance(acc.bufferView, int) and \
            0 <= acc.bufferView < len(self.g.bufferViews or []) else None
        if view is None:
            raise self.fail(f"accessor {index}: buffer view {acc.bufferView} does not exist")
        data = self.view(acc.bufferView)
        item = dtype.itemsize * width
        stride = view.byteStride or item
        start = acc.byteOffset or 0
        if not isinstance(start, int) or start < 0 or not isinstance(stride, int) or \
                stride < item:
            raise self.fail(f"accessor {index}: offset {start!r} / stride {stride!r} not valid")
        need = start + stride * (acc.count - 1) + item
        if need > len(data):
            raise self.fail(f"accessor {index} reaches past the end of its buffer view "
                            f"({need} > {len(data)} bytes): truncated file?")
        raw = np.frombuffer(data, dtype=np.uint8, count=need - start, offset=start)
        if stride == item:
            return raw.view(dtype).reshape(acc.count, width)
        rows = np.lib.stride_tricks.as_strided(raw, (acc.count, item), (stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(acc.count, width)

    def _sparse(self, index, acc, dtype, width, out) -> None:
        sp = acc.sparse
        try:
            n = int(sp.count)
            if not 0 < n <= acc.count:
                raise ValueError
            itype = np.dtype(DTYPES[sp.indices.componentType]).newbyteorder("<")
            if itype.kind != "u":
                raise ValueError
            idata = self.view(sp.indices.bufferView)
            vdata = self.view(sp.values.bufferView)
            ioff, voff = sp.indices.byteOffset or 0, sp.values.byteOffset or 0
        except (AttributeError, KeyError, TypeError, ValueError):
            raise self.fail(f"accessor {index}: a sparse part that is not valid") from None
        if ioff + n * itype.itemsize > len(idata) or \
                voff + n * width * dtype.itemsize > len(vdata):
            raise self.fail(f"accessor {index}: sparse data past the end of its buffer view")
        idx = np.frombuffer(idata, dtype=itype, count=n, offset=ioff).astype(np.int64)
        if idx.max() >= acc.count:
            raise self.fail(f"accessor {index}: a sparse index ({int(idx.max())}) past its "
                            f"{acc.count} elements")
        vals = np.frombuffer(vdata, dtype=dtype, count=n * width, offset=voff)
        out[idx] = vals.reshape(n, width)
