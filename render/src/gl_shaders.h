// The GLSL twin of shading.h: Sample = Textures::Sample (LINEAR, CLAMP_TO_EDGE), Shade = Shade,
// RayBox = RayBox, ReliefSearch = ReliefSearch. One program per KIND (defined after #version):
// 0 the bump plane, 1 the mesh, 2 a box — so that no program carries another's loops.
#pragma once

namespace toile::render::detail {

inline constexpr const char* kVertexShader = R"(#version 450 core
layout(location = 0) in vec3 a_unit;   // a corner of the unit cube or quad
layout(location = 1) in vec3 a_lo;     // per instance: the volume
layout(location = 2) in vec3 a_hi;
layout(location = 3) in float a_alpha;
uniform ivec2 u_grid;
uniform float u_pitch;
uniform mat4 u_clip_from_world;
uniform sampler2D u_geometry;
out vec3 v_world;
flat out vec3 v_lo;
flat out vec3 v_hi;
flat out float v_alpha;
void main() {
#if KIND == 1
  ivec2 ij = ivec2(gl_VertexID % u_grid.x, gl_VertexID / u_grid.x);
  vec3 p = vec3(vec2(ij) * u_pitch, texelFetch(u_geometry, ij, 0).r);
#else
  vec3 p = mix(a_lo, a_hi, a_unit);
#endif
  v_world = p;
  v_lo = a_lo;
  v_hi = a_hi;
  v_alpha = a_alpha;
  gl_Position = u_clip_from_world * vec4(p, 1.0);
}
)";

inline constexpr const char* kFragmentShader = R"(#version 450 core
in vec3 v_world;
flat in vec3 v_lo;
flat in vec3 v_hi;
flat in float v_alpha;
uniform ivec2 u_grid;
uniform float u_pitch;
uniform mat4 u_clip_from_world;
uniform vec3 u_eye;
uniform vec3 u_light;
uniform float u_step_texels;
uniform int u_min_steps;
uniform int u_max_steps;
uniform int u_binary_steps;
uniform bool u_show_boxes;
uniform int u_parallax_iterations;
uniform sampler2D u_geometry;
uniform sampler2D u_rho_d;
uniform sampler2D u_rho_s;
uniform sampler2D u_lobe;
layout(location = 0) out vec4 o_colour;

vec4 Sample(sampler2D s, vec2 xy) {
  vec2 uv = clamp(xy / u_pitch, vec2(0.0), vec2(u_grid - 1));
  return textureLod(s, (uv + 0.5) / vec2(u_grid), 0.0);
}
float Height(vec2 xy) {
  vec2 uv = clamp(xy / u_pitch, vec2(0.0), vec2(u_grid - 1));
  ivec2 ij = min(ivec2(uv), u_grid - 2);
  vec2 f = uv - vec2(ij);
  float h00 = texelFetch(u_geometry, ij, 0).r, h10 = texelFetch(u_geometry, ij + ivec2(1, 0), 0).r;
  float h01 = texelFetch(u_geometry, ij + ivec2(0, 1), 0).r, h11 = texelFetch(u_geometry, ij + ivec2(1, 1), 0).r;
  return f.x >= f.y ? h00 + f.x * (h10 - h00) + f.y * (h11 - h10) : h00 + f.y * (h01 - h00) + f.x * (h11 - h01);
}

bool PlanePoint(vec3 o, vec3 d, inout vec3 p) {
  vec2 extent = vec2(u_grid - 1) * u_pitch;
  bool outside = p.x < 0.0 || p.y < 0.0 || p.x > extent.x || p.y > extent.y;
  bool settled = false;
  for (int k = 0; k < u_parallax_iterations && !settled; ++k) {
    vec3 next = o + d * ((Sample(u_geometry, p.xy).r - o.z) / d.z);
    settled = length(next.xy - p.xy) < 0.1 * u_pitch;
    p = next;
  }
  if (outside && !settled) return false;
  p.z = Sample(u_geometry, p.xy).r;
  return true;
}

vec3 Shade(vec3 p) {
  vec3 g = Sample(u_geometry, p.xy).rgb;
  vec3 rd = Sample(u_rho_d, p.xy).rgb;
  vec3 rs = Sample(u_rho_s, p.xy).rgb;
  vec4 lobe = Sample(u_lobe, p.xy);
  vec3 n = normalize(vec3(g.g, g.b, sqrt(max(0.0, 1.0 - g.g * g.g - g.b * g.b))));
  float n_dot_l = dot(n, u_light);
  if (n_dot_l <= 0.0) return vec3(0.0);
  vec3 v = normalize(u_eye - p);
  vec3 tu = normalize(vec3(1.0, 0.0, 0.0) - n * n.x);
  vec3 tb = cross(n, tu);
  float d = lobe.x * dot(tu, v) * dot(tu, u_light) + lobe.y * dot(tb, v) * dot(tb, u_light) +
            lobe.z * dot(n, v) * n_dot_l;
  float term = d > 0.0 ? min(pow(d, lobe.w), 1e4) : 0.0;  // kMaxLobeTerm (shading.h)
  return (rd + rs * term) * (n_dot_l * 3.14159265358979);
}

bool RayBox(vec3 o, vec3 d, vec3 lo, vec3 hi, out float t_in, out float t_out) {
  t_in = 0.0;
  t_out = 1e30;
  for (int a = 0; a < 3; ++a) {
    if (abs(d[a]) < 1e-12) {
      if (o[a] < lo[a] || o[a] > hi[a]) return false;
      continue;
    }
    float t0 = (lo[a] - o[a]) / d[a], t1 = (hi[a] - o[a]) / d[a];
    if (t0 > t1) { float s = t0; t0 = t1; t1 = s; }
    t_in = max(t_in, t0);
    t_out = min(t_out, t1);
  }
  return t_in < t_out;
}

bool Below(vec3 o, vec3 d, float t) {
  vec3 p = o + d * t;
  return p.z <= Height(p.xy);
}

bool ReliefSearch(vec3 o, vec3 d, float t_in, float t_out, out float t_hit) {
  float footprint = length(d.xy) * (t_out - t_in) / u_pitch;
  int steps = clamp(int(ceil(footprint / u_step_texels)), u_min_steps, u_max_steps);
  float dt = (t_out - t_in) / float(steps);
  t_hit = t_in;
  bool start = Below(o, d, t_in);
  float previous = t_in;
  for (int s = 1; s <= steps; ++s) {
    float current = t_in + dt * float(s);
    if (Below(o, d, current) != start) {
      float lo = previous, hi = current;
      for (int b = 0; b < u_binary_steps; ++b) {
        float mid = 0.5 * (lo + hi);
        if (Below(o, d, mid) != start) hi = mid; else lo = mid;
      }
      t_hit = 0.5 * (lo + hi);
      return true;
    }
    previous = current;
  }
  return false;
}

float Depth(vec3 p) {
  vec4 clip = u_clip_from_world * vec4(p, 1.0);
  return 0.5 * clip.z / clip.w + 0.5;
}

void main() {
#if KIND == 0
  vec2 extent = vec2(u_grid - 1) * u_pitch;
  vec3 p = v_world;
  if (!PlanePoint(u_eye, normalize(v_world - u_eye), p)) discard;
  if (p.x < 0.0 || p.y < 0.0 || p.x > extent.x || p.y > extent.y) discard;
  o_colour = vec4(Shade(p), 1.0);
#elif KIND == 1
  o_colour = vec4(Shade(v_world), 1.0);
#else
  {
    vec3 d = normalize(v_world - u_eye);
    float t_in, t_out, t_hit;
    if (!RayBox(u_eye, d, v_lo, v_hi, t_in, t_out)) discard;
    if (!ReliefSearch(u_eye, d, t_in, t_out, t_hit)) discard;
    vec3 p = u_eye + d * t_hit;
    vec3 c = Shade(p);
    if (u_show_boxes) c = c * 0.65 + vec3(v_alpha, 1.0 - v_alpha, 0.0) * 0.35;
    o_colour = vec4(c, v_alpha);
    gl_FragDepth = Depth(p);
  }
#endif
}
)";

}  // namespace toile::render::detail
