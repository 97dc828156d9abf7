"""Morph targets blended on the GPU side.

Each morphing part's position and normal deltas are uploaded once, into a
texture buffer (RGB32F: per target, ``n`` position deltas then ``n`` normal
deltas). A pose then costs a handful of uniforms, the active targets' slots
and weights, and the vertex shader (``shaders/mesh.vert``) adds them up:
no per-frame numpy over every vertex and no vertex buffer upload. A pose
with more active targets than the shader holds is deformed in numpy
instead, for that frame (never a pose with targets dropped).
"""

from __future__ import annotations

import numpy as np

MAX_ACTIVE = 64      # targets blended per draw (MAX_MORPHS in mesh.vert)
UNIT = 15            # the texture unit the deltas live on (pyrender's start at 0)


class MorphBuffer:
    """One part's deltas on the GPU; made and used with its GL context current."""

    def __init__(self, part):
        from OpenGL.GL import (GL_MAX_TEXTURE_BUFFER_SIZE, GL_RGB32F, GL_STATIC_DRAW,
                               GL_TEXTURE_BUFFER, glBindBuffer, glBindTexture, glBufferData,
                               glGenBuffers, glGenTextures, glGetIntegerv, glTexBuffer)

        self.names = list(part._names)
        self.slot = {k: i for i, k in enumerate(self.names)}
        self.vertices = len(part.vertices)
        data = np.ascontiguousarray(
            np.concatenate([part._stack, part.normal_deltas()], axis=1), dtype=np.float32)
        limit = int(glGetIntegerv(GL_MAX_TEXTURE_BUFFER_SIZE))
        if data.shape[0] * data.shape[1] > limit:
            raise MemoryError(f"{data.shape[0] * data.shape[1]} texels > {limit}")
        self.buffer = glGenBuffers(1)
        glBindBuffer(GL_TEXTURE_BUFFER, self.buffer)
        glBufferData(GL_TEXTURE_BUFFER, data.nbytes, data, GL_STATIC_DRAW)
        self.texture = glGenTextures(1)
        glBindTexture(GL_TEXTURE_BUFFER, self.texture)
        glTexBuffer(GL_TEXTURE_BUFFER, GL_RGB32F, self.buffer)
        glBindTexture(GL_TEXTURE_BUFFER, 0)
        glBindBuffer(GL_TEXTURE_BUFFER, 0)
        self.slots = np.zeros(0, np.int32)
        self.weights = np.zeros(0, np.float32)

    def pose(self, weights: dict[str, float]) -> bool:
        """Take a pose's weights; False when it has too many active targets
        for the shader (the caller deforms it in numpy)."""
        active = [(self.slot[k], w) for k, w in weights.items() if w and k in self.slot]
        if len(active) > MAX_ACTIVE:
            return False
        self.slots = np.array([s for s, _ in active], np.int32)
        self.weights = np.array([w for _, w in active], np.float32)
        return True

    def delete(self) -> None:
        from OpenGL.GL import glDeleteBuffers, glDeleteTextures

        glDeleteTextures([self.texture])
        glDeleteBuffers(1, [self.buffer])


class Uniforms:
    """exertion's per-draw uniforms (morphs, alpha cutoff, normal-map scale), their locations
    looked up once per shader program."""

    NAMES = ("morph_deltas", "morph_vertices", "morph_count", "morph_slot", "morph_weight",
             "alpha_cutoff", "normal_scale")

    def __init__(self):
        self._programs: dict[int, dict[str, int]] = {}

    def bind(self, program_id: int, morph: MorphBuffer | None, cutoff: float = -1.0,
             normal_scale: float = 1.0) -> None:
        """``cutoff``: fragments with less alpha are dropped (glTF's MASK);
        negative for none."""
        from OpenGL.GL import (GL_TEXTURE0, GL_TEXTURE_BUFFER, glActiveTexture, glBindTexture,
                               glGetUniformLocation, glUniform1f, glUniform1fv, glUniform1i,
                               glUniform1iv)

        loc = self._programs.get(program_id)
        if loc is None:
            loc = {n: glGetUniformLocation(program_id, n) for n in self.NAMES}
            self._programs[program_id] = loc
        if loc["morph_count"] == -1:          # a shader without morphing (pyrender's own)
            return
        if loc["alpha_cutoff"] != -1:
            glUniform1f(loc["alpha_cutoff"], cutoff)
        if loc["normal_scale"] != -1:
            glUniform1f(loc["normal_scale"], normal_scale)
        # the sampler always points at its own unit: two sampler types on one
        # unit make every draw of the program fail, used or not
        glUniform1i(loc["morph_deltas"], UNIT)
        k = 0 if morph is None else len(morph.slots)
        glUniform1i(loc["morph_count"], k)
        if k == 0:
            return
        glActiveTexture(GL_TEXTURE0 + UNIT)
        glBindTexture(GL_TEXTURE_BUFFER, morph.texture)
        glActiveTexture(GL_TEXTURE0)
        glUniform1i(loc["morph_vertices"], morph.vertices)
        glUniform1iv(loc["morph_slot"], k, morph.slots)
        glUniform1fv(loc["morph_weight"], k, morph.weights)
