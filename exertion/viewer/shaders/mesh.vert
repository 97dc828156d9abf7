#version 330 core
#extension GL_ARB_shading_language_420pack : require
// exertion's vertex shader for pyrender: as pyrender's own, but the normal
// matrix is mat3(M * inst_m) (heads are only moved rigidly), which spares a
// 4x4 inverse per vertex on software renderers; and morph targets are
// blended here (exertion/viewer/morph.py): deltas in a texture buffer,
// per target n position deltas then n normal deltas, only the active
// targets' slots and weights set per pose. With VERTEX_LIT (the light
// detail, drawn while the pose moves) the lights are summed here, per
// vertex, and the fragment shader only colours: on a software renderer
// that is a quarter of the frame; the sums are the fragment shader's own.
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

#ifdef VERTEX_LIT
struct DirectionalLight {
    vec3 direction;
    vec3 color;
    float intensity;
};
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;
uniform vec3 cam_pos;
out vec3 lit_diffuse;       // sum of radiance x wrapped Lambert / pi
out vec3 lit_specular;      // sum of radiance x highlight x ks / pi
#ifdef TWO_SIDED
out vec3 lit_diffuse_back;  // the same for the back face (normal reversed)
out vec3 lit_specular_back;
#endif

// as in mesh.frag's loop
void light_vertex(vec3 n, vec3 v, float rough, out vec3 diffuse, out vec3 specular)
{
    float shininess = 2.0 / (rough * rough * rough * rough);
    float ks = 0.06 * (1.0 - 0.7 * rough);
    diffuse = vec3(0.0);
    specular = vec3(0.0);
    for (int i = 0; i < n_directional_lights; i++) {
        vec3 l = -directional_lights[i].direction;
        vec3 radiance = directional_lights[i].color * directional_lights[i].intensity
                        * 0.31830988618;
        float nl = dot(n, l);
        diffuse += radiance * max((nl + 0.12) / 1.12, 0.0);
        vec3 h = normalize(l + v);
        float spec = nl > 0.0 ? pow(max(dot(n, h), 0.0), shininess) * (shininess + 8.0) / 8.0
                              : 0.0;
        specular += radiance * ks * spec;
    }
}
#endif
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
#ifdef VERTEX_LIT
    // roughness: the vertex colour's alpha (exertion's materials have a factor of 1)
    vec3 n = normalize(frag_normal), v = normalize(cam_pos - frag_position);
    float rough = clamp(color_multiplier.a, 0.05, 1.0);
    light_vertex(n, v, rough, lit_diffuse, lit_specular);
#ifdef TWO_SIDED
    light_vertex(-n, v, rough, lit_diffuse_back, lit_specular_back);
#endif
#endif
}
