#version 330 core
// exertion's fragment shader for pyrender: base colour (factor x vertex
// colour x texture, alpha cut or blended), Lambert diffuse with a slight
// wrap (skin) and a Blinn-Phong highlight whose size follows roughness, for
// up to MAX_DIRECTIONAL_LIGHTS directional lights; a tangent-space normal map
// with its tangent frame from screen-space derivatives (no TANGENT needed).
// With VERTEX_LIT the vertex shader has summed the lights (see mesh.vert).
// Far cheaper per pixel than pyrender's PBR shader on a software renderer,
// with the same inputs.
struct DirectionalLight {
    vec3 direction;
    vec3 color;
    float intensity;
};
struct Material {
    vec3 emissive_factor;
    vec4 base_color_factor;
    float metallic_factor;
    float roughness_factor;
#ifdef HAS_BASE_COLOR_TEX
    sampler2D base_color_texture;
#endif
#ifdef HAS_NORMAL_TEX
    sampler2D normal_texture;
#endif
};

uniform Material material;
#ifdef VERTEX_LIT
in vec3 lit_diffuse;
in vec3 lit_specular;
#ifdef TWO_SIDED
in vec3 lit_diffuse_back;
in vec3 lit_specular_back;
#endif
#else
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;
uniform vec3 cam_pos;
#endif
uniform vec3 ambient_light;
uniform float alpha_cutoff;     // glTF MASK: less alpha is not drawn; negative: none
uniform float normal_scale;     // glTF normalTexture.scale

in vec3 frag_position;
in vec3 frag_normal;
in vec4 color_multiplier;
#ifdef TEXCOORD_0_LOC
in vec2 uv_0;
#endif

out vec4 frag_color;

const float INV_PI = 0.31830988618;

void main()
{
#ifndef VERTEX_LIT
    vec3 n = normalize(frag_normal);
    vec3 v = normalize(cam_pos - frag_position);
    if (!gl_FrontFacing) n = -n;
#ifdef HAS_NORMAL_TEX
#ifdef TEXCOORD_0_LOC
    {
        // the cotangent frame of the surface at this pixel (Schueler 2006)
        vec3 dp1 = dFdx(frag_position), dp2 = dFdy(frag_position);
        vec2 duv1 = dFdx(uv_0), duv2 = dFdy(uv_0);
        vec3 dp2perp = cross(dp2, n), dp1perp = cross(n, dp1);
        vec3 t = dp2perp * duv1.x + dp1perp * duv2.x;
        vec3 b = dp2perp * duv1.y + dp1perp * duv2.y;
        float len2 = max(dot(t, t), dot(b, b));
        if (len2 > 0.0) {
            vec3 m = texture(material.normal_texture, uv_0).xyz * 2.0 - 1.0;
            m.xy *= normal_scale;
            float k = inversesqrt(len2);
            n = normalize(mat3(t * k, b * k, n) * m);
        }
    }
#endif
#endif
#endif
    // vertex colour alpha carries the roughness of the part (see merge_parts)
    vec4 base = vec4(material.base_color_factor.rgb * color_multiplier.rgb,
                     material.base_color_factor.a);
#ifdef HAS_BASE_COLOR_TEX
#ifdef TEXCOORD_0_LOC
    vec4 texel = texture(material.base_color_texture, uv_0);
    base *= vec4(pow(texel.rgb, vec3(2.2)), texel.a);     // sRGB image, linear lighting
#endif
#endif
    if (base.a < alpha_cutoff) discard;
#ifdef VERTEX_LIT
    vec3 diffuse = lit_diffuse, specular = lit_specular;
#ifdef TWO_SIDED
    if (!gl_FrontFacing) {
        diffuse = lit_diffuse_back;
        specular = lit_specular_back;
    }
#endif
    vec3 color = base.rgb * (ambient_light + diffuse) + specular + material.emissive_factor;
#else
    float rough = clamp(material.roughness_factor * color_multiplier.a, 0.05, 1.0);
    float shininess = 2.0 / (rough * rough * rough * rough) ;
    float ks = 0.06 * (1.0 - 0.7 * rough);
    vec3 color = base.rgb * ambient_light + material.emissive_factor;
    for (int i = 0; i < n_directional_lights; i++) {
        vec3 l = -directional_lights[i].direction;
        vec3 radiance = directional_lights[i].color * directional_lights[i].intensity;
        float nl = dot(n, l);
        float diffuse = max((nl + 0.12) / 1.12, 0.0);
        vec3 h = normalize(l + v);
        float spec = nl > 0.0 ? pow(max(dot(n, h), 0.0), shininess) * (shininess + 8.0) / 8.0 : 0.0;
        color += radiance * (base.rgb * diffuse * INV_PI + ks * spec * INV_PI);
    }
#endif
    frag_color = clamp(vec4(pow(color, vec3(1.0 / 2.2)), base.a), 0.0, 1.0);
}
