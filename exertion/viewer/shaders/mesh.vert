#version 330 core
// exertion's vertex shader for pyrender: as pyrender's own, but the normal
// matrix is mat3(M * inst_m) (heads are only moved rigidly), which spares a
// 4x4 inverse per vertex on software renderers.
layout(location = 0) in vec3 position;
#ifdef NORMAL_LOC
layout(location = NORMAL_LOC) in vec3 normal;
#endif
#ifdef COLOR_0_LOC
layout(location = COLOR_0_LOC) in vec4 color_0;
#endif
layout(location = INST_M_LOC) in mat4 inst_m;

uniform mat4 M;
uniform mat4 V;
uniform mat4 P;

out vec3 frag_position;
out vec3 frag_normal;
out vec4 color_multiplier;

void main()
{
    mat4 MI = M * inst_m;
    vec4 world = MI * vec4(position, 1.0);
    gl_Position = P * V * world;
    frag_position = world.xyz;
#ifdef NORMAL_LOC
    frag_normal = mat3(MI) * normal;
#else
    frag_normal = vec3(0.0, 0.0, 1.0);
#endif
#ifdef COLOR_0_LOC
    color_multiplier = color_0;
#else
    color_multiplier = vec4(1.0);
#endif
}
