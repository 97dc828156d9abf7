#version 330 core
#extension GL_ARB_shading_language_420pack : require
// exertion's vertex shader for pyrender: as pyrender's own, but the normal
// matrix is mat3(M * inst_m) (heads are only moved rigidly), which spares a
// 4x4 inverse per vertex on software renderers; and morph targets are
// blended here (exertion/viewer/morph.py): deltas in a texture buffer,
// per target n position deltas then n normal deltas, only the active
// targets' slots and weights set per pose.
layout(location = 0) in vec3 position;
#ifdef NORMAL_LOC
layout(location = NORMAL_LOC) in vec3 normal;
#endif
#ifdef TEXCOORD_0_LOC
layout(location = TEXCOORD_0_LOC) in vec2 texcoord_0;
#endif
#ifdef COLOR_0_LOC
layout(location = COLOR_0_LOC) in vec4 color_0;
#endif
layout(location = INST_M_LOC) in mat4 inst_m;

uniform mat4 M;
uniform mat4 V;
uniform mat4 P;

#define MAX_MORPHS 64
// its own unit from the start (morph.UNIT): a texture's sampler2D takes unit 0,
// and two sampler types on one unit fail the program's validation
layout(binding = 15) uniform samplerBuffer morph_deltas;
uniform int morph_vertices;
uniform int morph_count;
uniform int morph_slot[MAX_MORPHS];
uniform float morph_weight[MAX_MORPHS];

out vec3 frag_position;
out vec3 frag_normal;
out vec4 color_multiplier;
#ifdef TEXCOORD_0_LOC
out vec2 uv_0;
#endif

void main()
{
    vec3 p = position;
#ifdef NORMAL_LOC
    vec3 nrm = normal;
#endif
    for (int i = 0; i < morph_count; i++) {
        int base = morph_slot[i] * 2 * morph_vertices + gl_VertexID;
        p += morph_weight[i] * texelFetch(morph_deltas, base).xyz;
#ifdef NORMAL_LOC
        nrm += morph_weight[i] * texelFetch(morph_deltas, base + morph_vertices).xyz;
#endif
    }
    mat4 MI = M * inst_m;
    vec4 world = MI * vec4(p, 1.0);
    gl_Position = P * V * world;
    frag_position = world.xyz;
#ifdef NORMAL_LOC
    frag_normal = mat3(MI) * nrm;
#else
    frag_normal = vec3(0.0, 0.0, 1.0);
#endif
#ifdef TEXCOORD_0_LOC
    uv_0 = texcoord_0;
#endif
#ifdef COLOR_0_LOC
    color_multiplier = color_0;
#else
    color_multiplier = vec4(1.0);
#endif
}
