"""Offscreen rendering of a Head with pyrender (EGL on Mesa here).

The scene is built once. Morph targets are blended on the GPU side
(``morph.py``: deltas uploaded once, only weights set per pose); with
pyrender's stock shader, or ``gpu_morph=False``, a pose rewrites the vertex
buffers of the morphing parts instead (deformed in numpy). An unchanged
pose and view is not drawn again. The camera frames the face
automatically from the head's bounds; a key, a fill and a rim light at
grazing angles bring out creases.
"""

from __future__ import annotations

import contextlib
import os
import threading
from pathlib import Path

import numpy as np

from exertion.errors import ExertionError
from exertion.viewer.head import Head, look_key, merge_parts
from exertion.viewer.lod import INTERACTIVE_TRIANGLES, budgets, light_parts, motion_targets
from exertion.viewer.morph import MorphBuffer, Uniforms

BACKGROUND = (0.17, 0.18, 0.20)
SHADERS = Path(__file__).with_name("shaders")


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    eye, target, up = (np.asarray(x, dtype=float) for x in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = s, u, -f, eye
    return m


class RenderError(ExertionError):
    """No offscreen OpenGL here (one line, exit 1)."""


def choose_gl_platform() -> None:
    """PyOpenGL picks its platform when OpenGL is first imported: EGL unless
    the user chose (OSMesa fails with pyrender's pinned PyOpenGL; GLX needs a
    display). Called when the first renderer is made, not on import."""
    import sys

    if "OpenGL" not in sys.modules:
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


def _keep_display(platform) -> None:
    """pyrender's EGL platform terminates the EGL display when one renderer
    is deleted, which breaks every other renderer of the process (they share
    the display). Destroy only this renderer's context."""
    if not hasattr(platform, "_egl_display"):
        return

    def delete_context():
        from OpenGL.EGL import eglDestroyContext

        if platform._egl_display is not None and platform._egl_context is not None:
            eglDestroyContext(platform._egl_display, platform._egl_context)
        platform._egl_context = None
        platform._egl_display = None

    platform.delete_context = delete_context


_SAMPLES_LOCK = threading.Lock()


@contextlib.contextmanager
def _samples(n: int):
    """pyrender creates its multisample framebuffer with 4 samples, fixed;
    while the first frame configures it, ask for ``n`` instead."""
    import pyrender.renderer as R

    if n == 4:
        yield
        return
    with _SAMPLES_LOCK:
        original = R.glRenderbufferStorageMultisample
        R.glRenderbufferStorageMultisample = (
            lambda target, _s, fmt, w, h: original(target, n, fmt, w, h))
        try:
            yield
        finally:
            R.glRenderbufferStorageMultisample = original


def _programs():
    """exertion's shaders, with two defines pyrender does not set: VERTEX_LIT
    while the light detail is drawn (the lights summed per vertex, see
    shaders/mesh.vert), and TWO_SIDED for a double-sided material's draws."""
    from pyrender.shader_program import ShaderProgramCache

    class Programs(ShaderProgramCache):
        vertex_lit = False
        two_sided = False

        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None,
                        defines=None):
            defines = dict(defines or {})
            if self.vertex_lit and fragment_shader == "mesh.frag":
                defines["VERTEX_LIT"] = 1
                if self.two_sided:
                    defines["TWO_SIDED"] = 1
            program = super().get_program(vertex_shader, fragment_shader, geometry_shader,
                                          defines)
            if "set_uniform" not in vars(program):
                program.set_uniform = _remembered_locations(program)
            return program

    return Programs(shader_dir=str(SHADERS))


def _remembered_locations(program):
    """pyrender's ``set_uniform`` asks GL for the uniform's location on every
    call (some 40 a frame), and raises and swallows an error for each one
    exertion's shaders do not have; this asks once per name."""
    from OpenGL.GL import GL_TRUE, glGetUniformLocation, glUniform1f, glUniform1i, glUniform1ui

    locations: dict[str, int] = {}
    table = program._FUNC_MAP

    def set_uniform(name, value, unsigned=False):
        loc = locations.get(name)
        if loc is None:
            loc = locations[name] = glGetUniformLocation(program._program_id, name)
        if loc == -1:
            return
        if isinstance(value, np.ndarray):
            if value.ndim == 1:
                if np.issubdtype(value.dtype, np.unsignedinteger) or unsigned:
                    kind, value = "u", value.astype(np.uint32)
                elif np.issubdtype(value.dtype, np.integer):
                    kind, value = "i", value.astype(np.int32)
                else:
                    kind, value = "f", value.astype(np.float32)
                table[(value.shape[0], kind)](loc, 1, value)
            else:
                table[value.shape[:2]](loc, 1, GL_TRUE, value)
        elif isinstance(value, float):
            glUniform1f(loc, value)
        elif isinstance(value, (bool, int)):
            (glUniform1ui if unsigned else glUniform1i)(loc, int(value))
    return set_uniform


def _scale(k: float) -> float:
    return float(min(max(k, 0.25), 1.0))


class HeadRenderer:
    """Renders a head with channel values, offscreen.

    Parameters
    ----------
    head : Head
        The mesh parts, morph targets and channel mapping.
    width, height : int
        Image size in pixels.
    background : tuple of float
        RGB in 0-1.
    yfov : float
        Vertical field of view (radians); the camera frames the face.
    samples : int
        Multisample anti-aliasing (0 for interactive views, 4 for stills).
    turn_deg : float
        Turn the view around the head.
    stock_shader : bool
        pyrender's PBR shader instead of exertion's cheaper one.
    gpu_morph : bool
        Blend morph targets in the vertex shader (exertion's shader only);
        False deforms in numpy and uploads the vertices (for comparison).
    light_triangles : int or None
        The triangle budget of the simplified mesh drawn at ``set_detail
        ("light")``; None: no simplified mesh.

    Raises
    ------
    RenderError
        No offscreen OpenGL here (EGL/Mesa missing).

    Notes
    -----
    Not thread-safe: one renderer per thread (its GL context belongs to the
    thread that made it). Use as a context manager, or call ``close``.

    Examples
    --------
    >>> with HeadRenderer(open_head(), 256, 256) as r:     # doctest: +SKIP
    ...     rgb = r.render({"mouth_open": 0.8})
    """

    def __init__(self, head: Head, width: int = 512, height: int = 512,
                 background=BACKGROUND, yfov: float = 0.42, samples: int = 0,
                 turn_deg: float = 0.0, stock_shader: bool = False, gpu_morph: bool = True,
                 light_triangles: int | None = INTERACTIVE_TRIANGLES, light_scale: float = 1.0):
        """``samples``: multisample anti-aliasing (pyrender always uses 4; on a
        software renderer that doubles the frame time, so interactive views use
        0 and still images 4). ``stock_shader``: pyrender's PBR shader instead
        of exertion's cheaper one (for comparison). ``light_scale``: the
        light detail's image is this much smaller a side (the annotator
        scales it up; a software renderer's time follows the pixels too)."""
        choose_gl_platform()
        try:
            import pyrender
        except Exception as e:  # pragma: no cover - depends on the machine
            raise RenderError(f"cannot load pyrender/OpenGL ({e})") from None
        self.head = head
        self.width, self.height = width, height
        self.light_scale = _scale(light_scale)
        self._pyrender = pyrender
        self.stock_shader = stock_shader
        self.scene = pyrender.Scene(bg_color=[*background, 1.0], ambient_light=[0.22] * 3)
        self._prims = []
        self._weights_key = None
        # Parts are drawn merged by look (sides, texture, alpha): far fewer
        # draw calls, and one buffer update per pose for each.
        looks: dict[tuple, list] = {}
        for p in head.parts:
            looks.setdefault(look_key(p), []).append(p)
        groups = [merge_parts(ps, f"look {i}") for i, ps in enumerate(looks.values())]
        # A lighter index buffer per group to draw while the pose changes
        # (lod.py); it shares the group's vertices and morph deltas. The
        # budget is shared by part, however the parts merge for drawing.
        driven = {t for entries in head.mapping.values() for t, _ in entries}
        rest_normals = [g.deform_normals({}) for g in groups]
        counts = [[len(p.faces) for p in ps] for ps in looks.values()]
        light = [None] * len(groups)
        if light_triangles is not None:
            shares = iter(budgets([c for cs in counts for c in cs], light_triangles))
            light = [light_parts(g.faces, cs, g.vertices, [next(shares) for _ in cs], n,
                                 motion_targets(g, driven))
                     for g, cs, n in zip(groups, counts, rest_normals)]
        self._meshes = {"full": [], "light": []}
        self._shares = {}                      # id(light primitive) -> id(its full one)
        self._cutoff = {}                      # id(primitive) -> its alpha cutoff (MASK)
        self._bump = {}                        # id(primitive) -> its normal map's scale
        for part, normals, light_f in zip(groups, rest_normals, light):
            colours = np.asarray(part.colours, np.float32)
            material, light_material = self._materials(part)
            full = self._add_mesh(part, part.faces, "full", normals, colours, material)
            if light_f is None:                # light enough already: drawn as it is
                self._meshes["light"].append(self._meshes["full"][-1])
            else:
                lighter = self._add_mesh(part, light_f, "light", normals, colours,
                                         light_material)
                self._shares[id(lighter)] = id(full)
        self.detail = "full"
        self._frame(yfov, turn_deg)
        self.renderer = None
        try:
            self.renderer = pyrender.OffscreenRenderer(width, height)
        except Exception as e:
            raise RenderError(f"cannot open an offscreen OpenGL context ({e}); on Linux "
                              "install libegl1 libegl-mesa0 libgl1-mesa-dri and set "
                              "PYOPENGL_PLATFORM=egl") from None
        _keep_display(self.renderer._platform)
        self._programs = None
        if not stock_shader:
            self._programs = self.renderer._renderer._program_cache = _programs()
        self._thread = threading.get_ident()
        self.samples = samples
        self._configured = False
        self._pending = None                    # weights waiting to be uploaded
        self._last = self._last_depth = None    # the last image and depth map
        self._want_depth = False                # read the depth map back too
        self.gpu_morph = gpu_morph and not stock_shader
        self._morphs: dict[int, MorphBuffer] = {}   # id(primitive) -> its deltas on the GPU
        self._deformed: set[int] = set()            # primitives whose buffer holds a pose
        self._dirty = True                          # something changed since the last image

    def _materials(self, part):
        """pyrender materials for a merged group, (full, light): white factor
        (the vertex colours carry each part's), the group's alpha, texture
        and glow; the full one with the normal map (exertion's shader builds
        its tangent frame from screen-space derivatives: files seldom carry
        tangents), the light one without, as the pose is moving then. They
        share one base colour texture."""
        base = self._texture(part.texture)

        def material(bumps):
            return self._pyrender.MetallicRoughnessMaterial(
                baseColorFactor=[1.0, 1.0, 1.0, part.base_colour[3]], metallicFactor=0.0,
                roughnessFactor=1.0, doubleSided=part.double_sided, baseColorTexture=base,
                normalTexture=bumps, alphaMode=part.alpha_mode,
                alphaCutoff=part.alpha_cutoff, emissiveFactor=list(part.emissive))

        plain = material(None)
        if self.stock_shader or part.normal_texture is None:
            return plain, plain
        return material(self._texture(part.normal_texture)), plain

    def _texture(self, tex):
        if tex is None:
            return None
        pyrender = self._pyrender
        sampler = pyrender.Sampler(magFilter=tex.mag_filter, minFilter=tex.min_filter,
                                   wrapS=tex.wrap_s, wrapT=tex.wrap_t)
        pixels = tex.pixels
        if not tex.has_alpha:          # RGBA rows are 4-byte aligned, as GL unpacks them
            pixels = np.dstack([pixels, np.full(pixels.shape[:2], 255, np.uint8)])
        return pyrender.Texture(source=pixels, sampler=sampler, source_channels="RGBA")

    def _add_mesh(self, part, faces, detail, normals, colours, material):
        uv = None if part.uv is None else np.column_stack([part.uv[:, 0], 1.0 - part.uv[:, 1]])
        prim = self._pyrender.Primitive(positions=part.vertices, normals=normals, indices=faces,
                                        color_0=colours, texcoord_0=uv, material=material)
        if part.alpha_mode == "MASK":
            self._cutoff[id(prim)] = part.alpha_cutoff
        if material.normalTexture is not None:
            self._bump[id(prim)] = part.normal_scale
        mesh = self._pyrender.Mesh([prim], name=f"{part.name} ({detail})")
        mesh.is_visible = detail == "full"
        self.scene.add(mesh)
        self._meshes[detail].append(mesh)
        self._prims.append((part, prim, colours))
        return prim

    def _start_hook(self) -> None:
        """Deltas to the GPU (with ``gpu_morph``), and a hook that sets each
        draw's own uniforms (pyrender binds the program, then draws the
        primitive)."""
        try:
            for part, prim, _ in (self._prims if self.gpu_morph else ()):
                if part.targets:
                    shared = self._shares.get(id(prim))
                    self._morphs[id(prim)] = (self._morphs[shared] if shared is not None
                                              else MorphBuffer(part))
        except MemoryError:         # more deltas than a texture buffer holds here
            self._release_morphs()
            self.gpu_morph = False
        uniforms = Uniforms()
        r = self.renderer._renderer
        self._pyrender_read = r._read_main_framebuffer
        inner, choose = r._bind_and_draw_primitive, r._get_primitive_program
        morphs, cutoff, bump, programs = self._morphs, self._cutoff, self._bump, self._programs

        def draw(primitive, pose, program, flags):
            uniforms.bind(program._program_id, morphs.get(id(primitive)),
                          cutoff.get(id(primitive), -1.0), bump.get(id(primitive), 1.0))
            inner(primitive=primitive, pose=pose, program=program, flags=flags)

        def program(primitive, flags, program_flags):
            programs.two_sided = bool(primitive.material.doubleSided)
            return choose(primitive, flags, program_flags)
        r._bind_and_draw_primitive, r._get_primitive_program = draw, program
        # pyrender asks GL for its texture-unit limit on every draw; it does not change
        limits = {}
        compute = r._compute_max_n_lights
        r._compute_max_n_lights = lambda flags: limits.get(flags) or limits.setdefault(
            flags, compute(flags))
        r._read_main_framebuffer = self._read_framebuffer

    def _read_framebuffer(self, scene, flags):
        """pyrender's read-back, without the depth map unless it is wanted
        (render_with_depth): reading and converting it cost as much as the
        image. Returns (RGB image, depth or None)."""
        from OpenGL.GL import (GL_COLOR_BUFFER_BIT, GL_DRAW_FRAMEBUFFER, GL_LINEAR,
                               GL_READ_FRAMEBUFFER, GL_RGB, GL_UNSIGNED_BYTE,
                               glBindFramebuffer, glBlitFramebuffer, glReadPixels)

        r = self.renderer._renderer
        if self._want_depth:
            return self._pyrender_read(scene, flags)
        width, height = r._main_fb_dims
        glBindFramebuffer(GL_READ_FRAMEBUFFER, r._main_fb_ms)
        glBindFramebuffer(GL_DRAW_FRAMEBUFFER, r._main_fb)
        glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL_COLOR_BUFFER_BIT,
                          GL_LINEAR)
        glBindFramebuffer(GL_READ_FRAMEBUFFER, r._main_fb)
        buf = glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE)
        color = np.frombuffer(buf, np.uint8).reshape(height, width, 3)
        return np.flip(color, axis=0), None

    def _release_morphs(self) -> None:
        for m in {id(m): m for m in self._morphs.values()}.values():
            m.delete()
        self._morphs.clear()

    def set_detail(self, detail: str) -> None:
        """"light" while the pose is changing (the simplified mesh where the
        head has one), "full" once it holds still."""
        if detail not in self._meshes:
            raise ValueError(f"detail is 'full' or 'light', not {detail!r}")
        if detail == self.detail:
            return
        for mesh in self._meshes[self.detail]:
            mesh.is_visible = False
        for mesh in self._meshes[detail]:
            mesh.is_visible = True
        self.detail = detail
        if self._programs is not None:
            self._programs.vertex_lit = detail == "light"
        self._viewport()

    def set_light_scale(self, scale: float) -> None:
        """The light detail's size a side, as a fraction of the image's (a
        view showing the image smaller asks for less)."""
        scale = _scale(scale)
        if scale != self.light_scale:
            self.light_scale = scale
            if self.detail == "light":
                self._viewport()

    def _viewport(self) -> None:
        k = self.light_scale if self.detail == "light" else 1.0
        self.renderer.viewport_width = max(16, round(self.width * k))
        self.renderer.viewport_height = max(16, round(self.height * k))
        self._dirty = True

    def _frame(self, yfov: float, turn_deg: float = 0.0) -> None:
        pyrender = self._pyrender
        lo, hi = self.head.face_bounds()
        full_lo, full_hi = self.head.bounds()
        size = hi - lo
        # the moving region (brows to chin) plus the forehead above it
        centre = np.array([(lo[0] + hi[0]) / 2, lo[1] + size[1] * 0.62, (lo[2] + hi[2]) / 2])
        half_h = size[1] * 0.92
        half_w = size[0] * 0.85 * self.height / self.width
        half = max(half_h, half_w)
        depth = full_hi[2] - centre[2]
        dist = half / np.tan(yfov / 2) + depth
        size = full_hi - full_lo
        a = np.radians(turn_deg)
        eye = centre + np.array([dist * np.sin(a), size[1] * 0.03, dist * np.cos(a)])
        cam = pyrender.PerspectiveCamera(yfov=yfov, znear=dist * 0.05, zfar=dist * 10,
                                         aspectRatio=self.width / self.height)
        self._camera_pose = look_at(eye, centre)
        self._camera_node = self.scene.add(cam, pose=self._camera_pose)
        r = dist
        key = pyrender.DirectionalLight(color=[1.0, 0.97, 0.92], intensity=3.2)
        fill = pyrender.DirectionalLight(color=[0.85, 0.9, 1.0], intensity=1.1)
        rim = pyrender.DirectionalLight(color=[1.0, 1.0, 1.0], intensity=1.6)
        self.scene.add(key, pose=look_at(centre + np.array([-0.7 * r, 0.9 * r, 0.8 * r]), centre))
        self.scene.add(fill, pose=look_at(centre + np.array([0.9 * r, 0.1 * r, 0.6 * r]), centre))
        self.scene.add(rim, pose=look_at(centre + np.array([0.3 * r, 0.8 * r, -1.0 * r]), centre))
        self._lights = [(key, 3.2), (fill, 1.1), (rim, 1.6)]
        self.camera_distance = dist

    def set_view(self, offset=(0.0, 0.0, 0.0), roll_deg: float = 0.0,
                 light_gain: float = 1.0) -> None:
        """Move the camera by ``offset`` (m, camera axes) and roll it; scale
        the lights: camera shake and changing light for generated videos."""
        m = self._camera_pose.copy()
        m[:3, 3] += m[:3, :3] @ np.asarray(offset, dtype=float)
        a = np.radians(roll_deg)
        roll = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        m[:3, :3] = m[:3, :3] @ roll
        self.scene.set_pose(self._camera_node, m)
        for light, base in self._lights:
            light.intensity = base * light_gain
        self._dirty = True

    # -- posing -----------------------------------------------------------
    def set_channels(self, values: dict[str, float]) -> None:
        self.set_targets(self.head.target_weights(values))

    def set_targets(self, weights: dict[str, float]) -> None:
        key = tuple(sorted((k, round(float(v), 6)) for k, v in weights.items() if v))
        if key == self._weights_key:
            return
        self._pending = weights
        self._weights_key = key
        self._dirty = True

    def _upload(self) -> None:
        weights = self._pending
        if weights is None:
            return
        self._pending = None
        deformed = {}           # id(part) -> its pose in numpy: a group's two meshes share it
        for part, prim, colours in self._prims:
            if not part.targets:
                continue
            morph = self._morphs.get(id(prim))
            if morph is not None and morph.pose(weights):
                if id(prim) in self._deformed:       # back to the rest pose in the buffer
                    self._write_vertices(prim, colours, self._deform(part, {}, deformed))
                    self._deformed.discard(id(prim))
                continue
            if morph is not None:                    # too many targets for the shader
                morph.pose({})
                self._deformed.add(id(prim))
            self._write_vertices(prim, colours, self._deform(part, weights, deformed))

    @staticmethod
    def _deform(part, weights, done: dict):
        key = (id(part), not weights)          # the pose, or the rest pose
        if key not in done:
            done[key] = (part.deform(weights).astype(np.float32),
                         part.deform_normals(weights).astype(np.float32))
        return done[key]

    @staticmethod
    def _write_vertices(prim, colours, pose) -> None:
        """A pose deformed in numpy, into the primitive's vertex buffer."""
        from OpenGL.GL import GL_ARRAY_BUFFER, GL_DYNAMIC_DRAW, glBindBuffer, glBufferData

        v, n = pose
        if not prim._in_context():
            prim.positions = v
            prim.normals = n
            return
        columns = [v, n] + ([prim.texcoord_0] if prim.texcoord_0 is not None else []) + [colours]
        data = np.ascontiguousarray(np.hstack(columns), dtype=np.float32)
        glBindBuffer(GL_ARRAY_BUFFER, prim._buffers[0])
        glBufferData(GL_ARRAY_BUFFER, data.nbytes, data, GL_DYNAMIC_DRAW)
        glBindBuffer(GL_ARRAY_BUFFER, 0)

    def render_with_depth(self, channels=None, targets=None):
        """(RGB image, depth map); depth is 0 where nothing was drawn."""
        self._want_depth = True
        try:
            if self._last_depth is None:
                self._dirty = True
            self.render(channels, targets)
        finally:
            self._want_depth = False
        return self._last, self._last_depth

    def render(self, channels: dict[str, float] | None = None,
               targets: dict[str, float] | None = None) -> np.ndarray:
        if threading.get_ident() != self._thread:
            raise RenderError("a HeadRenderer is used only by the thread that made it")
        if channels is not None:
            self.set_channels(channels)
        if targets is not None:
            self.set_targets(targets)
        if not self._dirty and self._last is not None:
            return self._last
        self.renderer._platform.make_current()
        if not self._configured:
            if not self.stock_shader:
                self._start_hook()
            self._upload()
            with _samples(self.samples):
                color, depth = self.renderer.render(self.scene)
            self._configured = True
        else:
            self._upload()
            color, depth = self.renderer.render(self.scene)
        self._last, self._last_depth = color, depth
        self._dirty = False
        return color

    def close(self) -> None:
        r = self.renderer
        if r is not None:
            if threading.get_ident() == self._thread:
                r._platform.make_current()
                self._release_morphs()
            r.delete()
            self.renderer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
