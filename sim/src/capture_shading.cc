// The capture renderer's shading: camera samples traced in packets, each hit shaded by its
// surface's reflectance under the lamp and the projector, with shadow rays; the projector's
// light transport traced once and reused for every pattern.
#include "capture_impl.h"

namespace toile::sim {

void CaptureRenderer::Impl::ShadeLafortune(const LafortuneMaterial& m, const Eigen::Vector3f& point,
                                           const Eigen::Vector3f& normal,
                                           const Eigen::Vector3f& tangent,
                                           const Eigen::Vector3f& to_eye, const Lighting& lighting,
                                           SampleShade& shade) const {
  const Eigen::Vector3f bitangent = normal.cross(tangent);
  const float v[3] = {to_eye.dot(tangent), to_eye.dot(bitangent), to_eye.dot(normal)};
  const bool specular = m.rho_s[0] > 0 || m.rho_s[1] > 0 || m.rho_s[2] > 0;
  const Eigen::Vector3f origin = point + normal * (4 * kRayEpsilonMm);
  auto add_light = [&](const Eigen::Vector3f& light_pos, double intensity, float u = -1,
                       float v_px = -1) {
    Eigen::Vector3f to_light = light_pos - point;
    const float d2 = to_light.squaredNorm();
    to_light /= std::sqrt(d2);
    const float cos_l = to_light.dot(normal);
    if (cos_l <= 0 || v[2] <= 0) return;
    const float l[3] = {to_light.dot(tangent), to_light.dot(bitangent), cos_l};
    const float e = float(intensity * cos_l / (d2 * kMm2ToM2));
    // The core Lafortune lobe, in single precision on this hot path.
    const float lobe = specular ? LafortuneLobeTerm<float>(float(m.lobe.cx), float(m.lobe.cy),
                                                           float(m.lobe.cz), float(m.lobe.k), v, l)
                                : 0.f;
    float rgb[3];
    for (int c = 0; c < 3; ++c) rgb[c] = (float(m.rho_d[c]) + float(m.rho_s[c]) * lobe) * e;
    shade.Add(origin, light_pos, rgb, u, v_px);
  };
  if (lighting.projector) {
    const Point3<frame::Projector> q =
        projector_from_rig * Point3<frame::Rig>(point.cast<double>());
    if (auto px = projector.Project(q); px && projector.intrinsics().Contains(*px)) {
      const float emission = BilinearSample(*lighting.projector, px->x(), px->y(), 0);
      if (emission > 0)
        add_light(rig_from_projector.translation().cast<float>(),
                  rig.projector.intensity_w_sr * emission, float(px->x()), float(px->y()));
    }
  }
  if (lighting.lamp_on && lighting.lamp_intensity_w_sr > 0) {
    add_light(lighting.lamp_position.xyz.cast<float>(), lighting.lamp_intensity_w_sr);
  }
  for (int c = 0; c < 3; ++c) shade.rgb[c] += float(m.rho_d[c] * lighting.ambient_irradiance);
}

void CaptureRenderer::Impl::ShadeHit(const Eigen::Vector3f& origin,
                                     const Eigen::Vector3f& direction, float t, unsigned geom,
                                     Eigen::Vector3f ng, const Lighting& lighting,
                                     SampleShade& shade) const {
  const Eigen::Vector3f point = origin + t * direction;
  const Eigen::Vector3f to_eye = -direction;
  ng.normalize();
  if (ng.dot(to_eye) < 0) ng = -ng;
  const Painting& p = *painting;
  switch (SurfaceOf(geom)) {
    case Surface::kPainting: {
      // Texel coordinates of the hit, then the heightfield's normal there (bilinear).
      const Eigen::Vector3f c = texel_from_rig_rotation * point + texel_from_rig_translation;
      const float fi = std::clamp(c.x(), 0.f, float(p.width() - 1)),
                  fj = std::clamp(c.y(), 0.f, float(p.height() - 1));
      const int i0 = std::min(int(fi), p.width() - 2), j0 = std::min(int(fj), p.height() - 2);
      const float ax = fi - i0, ay = fj - j0;
      const float* n00 = p.normal.view().pixel(i0, j0);
      const float* n10 = n00 + 3;
      const float* n01 = p.normal.view().pixel(i0, j0 + 1);
      const float* n11 = n01 + 3;
      Eigen::Vector3f n_canvas;
      for (int k = 0; k < 3; ++k) {
        n_canvas[k] =
            (1 - ay) * ((1 - ax) * n00[k] + ax * n10[k]) + ay * ((1 - ax) * n01[k] + ax * n11[k]);
      }
      // A cell across two surfaces (the rabbet's wall between canvas and frame) is a facet.
      const uint8_t r00 = p.region(i0, j0);
      const bool crease = p.region(i0 + 1, j0) != r00 || p.region(i0, j0 + 1) != r00 ||
                          p.region(i0 + 1, j0 + 1) != r00;
      Eigen::Vector3f normal = crease ? ng : (rig_from_canvas_rotation * n_canvas).normalized();
      if (normal.dot(to_eye) <= 0)
        normal = ng;  // seen edge-on past a smoothed normal: use the facet
      // fi, fj >= 0: adding 0.5 rounds them (std::lround would move the ties, and every scan).
      // NOLINTBEGIN(bugprone-incorrect-roundings)
      const int ti = std::min(int(fi + 0.5f), p.width() - 1),
                tj = std::min(int(fj + 0.5f), p.height() - 1);
      // NOLINTEND(bugprone-incorrect-roundings)
      const Eigen::Vector3f tangent = (canvas_x - normal * normal.dot(canvas_x)).normalized();
      ShadeLafortune(p.MaterialAt(ti, tj), point, normal, tangent, to_eye, lighting, shade);
      return;
    }
    case Surface::kWall:
      ShadeLafortune(p.materials[0], point, ng, (canvas_x - ng * ng.dot(canvas_x)).normalized(),
                     to_eye, lighting, shade);
      return;
    case Surface::kWhiteTarget:
    case Surface::kArtefact:
    case Surface::kBoard: {
      double albedo = SurfaceOf(geom) == Surface::kArtefact ? rig.targets.artefact_albedo
                                                            : rig.targets.white_target_albedo;
      if (SurfaceOf(geom) == Surface::kBoard) {
        const Point3<frame::Board> b =
            targets.board->Inverse() * Point3<frame::Rig>(point.cast<double>());
        const double tx = b.x() / board_width_mm * board_texture.width() - 0.5;
        const double ty = b.y() / board_height_mm * board_texture.height() - 0.5;
        albedo = BilinearSample(board_texture, tx, ty, 0);
      }
      LafortuneMaterial m;
      m.rho_d = {albedo / kPi, albedo / kPi, albedo / kPi};
      m.rho_s = {0, 0, 0};
      ShadeLafortune(m, point, ng, (canvas_x - ng * ng.dot(canvas_x)).normalized(), to_eye,
                     lighting, shade);
      return;
    }
    case Surface::kSphere: {
      // Chrome: a mirror of reflectance 0.6 showing the lamp (an emitting sphere) and the
      // ambient. The lamp's image is far smaller than a pixel, so the part of this sample's
      // footprint that reflects the lamp is integrated on an 8 x 8 grid of sub-rays against
      // the analytic sphere (point sampling would miss most highlights).
      constexpr float kReflectance = 0.6f;
      const float ambient = kReflectance * float(lighting.ambient_irradiance / kPi);
      shade.rgb[0] = shade.rgb[1] = shade.rgb[2] = ambient;
      if (!(lighting.lamp_on && lighting.lamp_intensity_w_sr > 0)) return;
      const Eigen::Vector3f lamp = lighting.lamp_position.xyz.cast<float>();
      const float lamp_r = float(rig.arm.lamp_radius_mm);
      const Eigen::Vector3f centre = sphere_centre;
      const float radius = float(rig.targets.sphere_radius_mm);
      const Eigen::Vector3f u = direction.unitOrthogonal(), w = direction.cross(u);
      constexpr int kSub = 8;
      int hits = 0;
      Eigen::Vector3f hit_point = point, hit_normal = ng, hit_target = lamp;
      for (int b = 0; b < kSub; ++b) {
        for (int a = 0; a < kSub; ++a) {
          const Eigen::Vector3f d = (direction + ((a + 0.5f) / kSub - 0.5f) * sample_angle * u +
                                     ((b + 0.5f) / kSub - 0.5f) * sample_angle * w)
                                        .normalized();
          const Eigen::Vector3f oc = origin - centre;
          const float half_b = oc.dot(d), c = oc.squaredNorm() - radius * radius,
                      disc = half_b * half_b - c;
          if (disc < 0) continue;
          const float t_hit = -half_b - std::sqrt(disc);
          if (t_hit <= 0) continue;
          const Eigen::Vector3f q = origin + t_hit * d, n = (q - centre) / radius;
          const Eigen::Vector3f r = d - 2 * d.dot(n) * n;
          const Eigen::Vector3f to_lamp = lamp - q;
          const float along = to_lamp.dot(r);
          if (along > 0 && (to_lamp - along * r).squaredNorm() < lamp_r * lamp_r) {
            if (hits++ == 0) {
              hit_point = q;
              hit_normal = n;
              hit_target = q + along * r;
            }
          }
        }
      }
      if (hits == 0) return;
      // The lamp replaces the ambient over the fraction of the footprint that sees it.
      const float lamp_radiance =
          kReflectance * float(lighting.lamp_intensity_w_sr / (kPi * lamp_r * lamp_r * kMm2ToM2));
      const float value = (lamp_radiance - ambient) * float(hits) / (kSub * kSub);
      const float rgb[3] = {value, value, value};
      shade.Add(hit_point + hit_normal * (4 * kRayEpsilonMm), hit_target, rgb);
      return;
    }
  }
}

void CaptureRenderer::Impl::TracePacket(int n, const Eigen::Vector3f& origin,
                                        const Eigen::Vector3f* directions, const Lighting& lighting,
                                        RTCIntersectContext& context, uint64_t& rays,
                                        float (*rgb)[3],
                                        std::vector<ProjectorTransport::Tap>* taps) const {
  alignas(16) int valid[4];
  RTCRayHit4 rh;
  for (int k = 0; k < 4; ++k) {
    valid[k] = k < n ? -1 : 0;
    rh.ray.org_x[k] = origin.x();
    rh.ray.org_y[k] = origin.y();
    rh.ray.org_z[k] = origin.z();
    rh.ray.dir_x[k] = directions[k < n ? k : 0].x();
    rh.ray.dir_y[k] = directions[k < n ? k : 0].y();
    rh.ray.dir_z[k] = directions[k < n ? k : 0].z();
    rh.ray.tnear[k] = 0;
    rh.ray.tfar[k] = std::numeric_limits<float>::infinity();
    rh.ray.mask[k] = 0xFFFFFFFF;
    rh.ray.flags[k] = 0;
    rh.ray.time[k] = 0;
    rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
  }
  rays += n;
  rtcIntersect4(valid, tracer->scene(), &context, &rh);
  SampleShade shades[4];
  for (int k = 0; k < n; ++k) {
    if (rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) continue;
    ShadeHit(origin, directions[k], rh.ray.tfar[k], rh.hit.geomID[k],
             Eigen::Vector3f(rh.hit.Ng_x[k], rh.hit.Ng_y[k], rh.hit.Ng_z[k]), lighting, shades[k]);
  }
  // Up to two shadow rays a sample, traced together.
  alignas(32) int shadow_valid[8];
  RTCRay8 shadow;
  int owner[8], slot[8];
  int count = 0;
  for (int k = 0; k < n; ++k) {
    for (int c = 0; c < shades[k].candidates; ++c) {
      const Candidate& cand = shades[k].candidate[c];
      Eigen::Vector3f d = cand.target - cand.origin;
      const float length = d.norm();
      d /= length;
      shadow.org_x[count] = cand.origin.x();
      shadow.org_y[count] = cand.origin.y();
      shadow.org_z[count] = cand.origin.z();
      shadow.dir_x[count] = d.x();
      shadow.dir_y[count] = d.y();
      shadow.dir_z[count] = d.z();
      shadow.tnear[count] = kRayEpsilonMm;
      shadow.tfar[count] = length * (1 - 1e-5f);
      shadow.mask[count] = 0xFFFFFFFF;
      shadow.flags[count] = 0;
      shadow.time[count] = 0;
      owner[count] = k;
      slot[count] = c;
      ++count;
    }
  }
  for (int i = 0; i < 8; ++i) shadow_valid[i] = i < count ? -1 : 0;
  if (count > 0) {
    rays += count;
    rtcOccluded8(shadow_valid, tracer->scene(), &context, &shadow);
  }
  for (int k = 0; k < n; ++k) std::copy(shades[k].rgb, shades[k].rgb + 3, rgb[k]);
  for (int i = 0; i < count; ++i) {
    if (shadow.tfar[i] < 0) continue;  // occluded
    const Candidate& cand = shades[owner[i]].candidate[slot[i]];
    if (taps && cand.u >= 0) {
      taps->push_back({cand.u, cand.v, {cand.rgb[0], cand.rgb[1], cand.rgb[2]}});
      continue;
    }
    for (int c = 0; c < 3; ++c) rgb[owner[i]][c] += cand.rgb[c];
  }
}

void CaptureRenderer::Impl::SampleDirections(int x, int y, int n, uint64_t sample_key,
                                             const Eigen::Matrix3f& rotation,
                                             Eigen::Vector3f* directions) const {
  CounterRng rng(sample_key, uint64_t(y) * camera.width() + x);
  const float* c00 = corner_rays.view().pixel(x, y);
  const float* c10 = corner_rays.view().pixel(x + 1, y);
  const float* c01 = corner_rays.view().pixel(x, y + 1);
  const float* c11 = corner_rays.view().pixel(x + 1, y + 1);
  float jitter[64][2];
  for (int s = 0; s < n * n; ++s) {
    const int mirror = n * n - 1 - s;
    if (s < mirror) {
      jitter[s][0] = float(rng.Uniform());
      jitter[s][1] = float(rng.Uniform());
    } else if (s == mirror) {
      jitter[s][0] = jitter[s][1] = 0.5f;
    } else {
      jitter[s][0] = 1 - jitter[mirror][0];
      jitter[s][1] = 1 - jitter[mirror][1];
    }
  }
  for (int s = 0; s < n * n; ++s) {
    const int sx = s % n, sy = s / n;
    const float fx = (sx + jitter[s][0]) / n, fy = (sy + jitter[s][1]) / n;
    // Bilinear interpolation of the undistorted corner rays.
    const float nx =
        (1 - fy) * ((1 - fx) * c00[0] + fx * c10[0]) + fy * ((1 - fx) * c01[0] + fx * c11[0]);
    const float ny =
        (1 - fy) * ((1 - fx) * c00[1] + fx * c10[1]) + fy * ((1 - fx) * c01[1] + fx * c11[1]);
    directions[s] = (rotation * Eigen::Vector3f(nx, ny, 1)).normalized();
  }
}

void CaptureRenderer::Impl::TracePixel(int x, int y, int n, uint64_t sample_key,
                                       const Eigen::Matrix3f& rotation,
                                       const Eigen::Vector3f& origin, const Lighting& lighting,
                                       RTCIntersectContext& context, uint64_t& rays, float* out,
                                       std::vector<ProjectorTransport::Tap>* taps) const {
  Eigen::Vector3f directions[64];
  SampleDirections(x, y, n, sample_key, rotation, directions);
  const size_t first_tap = taps ? taps->size() : 0;
  float sum[3] = {0, 0, 0};
  for (int s = 0; s < n * n; s += 4) {
    const int count = std::min(4, n * n - s);
    float rgb[4][3];
    TracePacket(count, origin, directions + s, lighting, context, rays, rgb, taps);
    for (int k = 0; k < count; ++k)
      for (int c = 0; c < 3; ++c) sum[c] += rgb[k][c];
  }
  const float inv_samples = 1.0f / float(n * n);
  for (int c = 0; c < 3; ++c) out[c] = sum[c] * inv_samples;
  if (taps)
    for (size_t t = first_tap; t < taps->size(); ++t)
      for (float& c : (*taps)[t].rgb) c *= inv_samples;
}

namespace {

// The camera's rows traced in parallel bands of 8, each band with one coherent intersect context
// and its own ray count (row(y, context, rays)); returns the rays of all of them.
template <typename Row>
uint64_t TraceRows(int h, const Row& row) {
  std::atomic<uint64_t> total_rays{0};
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    uint64_t rays = 0;
    for (int y = rows.begin(); y < rows.end(); ++y) row(y, context, rays);
    total_rays += rays;
  });
  return total_rays.load();
}

}  // namespace

Image<float> CaptureRenderer::RenderRadiance(const Lighting& lighting, uint64_t sample_key,
                                             RenderStats* stats) const {
  const Impl& m = *impl_;
  const int w = m.camera.width(), h = m.camera.height();
  const int n = static_cast<int>(std::lround(std::sqrt(m.rig.camera.samples_per_pixel)));
  Image<float> radiance(w, h, 3, 0.f);
  const Eigen::Matrix3f rotation = m.rig_from_camera.rotation_matrix().cast<float>();
  const Eigen::Vector3f origin = m.rig_from_camera.translation().cast<float>();
  const auto start = std::chrono::steady_clock::now();
  const uint64_t total_rays =
      TraceRows(h, [&](int y, RTCIntersectContext& context, uint64_t& rays) {
        for (int x = 0; x < w; ++x)
          m.TracePixel(x, y, n, sample_key, rotation, origin, lighting, context, rays,
                       radiance.view().pixel(x, y));
      });
  if (stats) {
    stats->rays = total_rays;
    stats->seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return radiance;
}

ProjectorTransport CaptureRenderer::TraceProjectorTransport(double ambient_irradiance,
                                                            uint64_t sample_key,
                                                            RenderStats* stats) const {
  const Impl& m = *impl_;
  const int w = m.camera.width(), h = m.camera.height();
  const int n = static_cast<int>(std::lround(std::sqrt(m.rig.camera.samples_per_pixel)));
  // Full white: every sample the projector reaches gets its tap, at unit emission.
  const Image<float> white(m.projector.width(), m.projector.height(), 1, 1.f);
  Lighting lighting;
  lighting.projector = &white;
  lighting.ambient_irradiance = ambient_irradiance;
  const Eigen::Matrix3f rotation = m.rig_from_camera.rotation_matrix().cast<float>();
  const Eigen::Vector3f origin = m.rig_from_camera.translation().cast<float>();
  ProjectorTransport out;
  out.ambient = Image<float>(w, h, 3, 0.f);
  std::vector<std::vector<ProjectorTransport::Tap>> row_taps(h);
  std::vector<std::vector<uint32_t>> row_counts(h, std::vector<uint32_t>(w));
  const auto start = std::chrono::steady_clock::now();
  const uint64_t total_rays =
      TraceRows(h, [&](int y, RTCIntersectContext& context, uint64_t& rays) {
        std::vector<ProjectorTransport::Tap>& taps = row_taps[size_t(y)];
        for (int x = 0; x < w; ++x) {
          const size_t before = taps.size();
          m.TracePixel(x, y, n, sample_key, rotation, origin, lighting, context, rays,
                       out.ambient.view().pixel(x, y), &taps);
          row_counts[size_t(y)][size_t(x)] = uint32_t(taps.size() - before);
        }
      });
  out.first.reserve(size_t(w) * size_t(h) + 1);
  out.first.push_back(0);
  for (int y = 0; y < h; ++y) {
    for (const uint32_t count : row_counts[size_t(y)])
      out.first.push_back(out.first.back() + count);
    out.taps.insert(out.taps.end(), row_taps[size_t(y)].begin(), row_taps[size_t(y)].end());
    std::vector<ProjectorTransport::Tap>().swap(row_taps[size_t(y)]);
  }
  if (stats) {
    stats->rays = total_rays;
    stats->seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return out;
}

Image<float> RenderThrough(const ProjectorTransport& transport, const Image<float>* emission) {
  const int w = transport.ambient.width(), h = transport.ambient.height();
  Image<float> radiance = transport.ambient.Clone();
  if (!emission) return radiance;
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y)
      for (int x = 0; x < w; ++x) {
        const size_t p = size_t(y) * size_t(w) + size_t(x);
        float* out = radiance.view().pixel(x, y);
        for (uint32_t t = transport.first[p]; t < transport.first[p + 1]; ++t) {
          const ProjectorTransport::Tap& tap = transport.taps[t];
          const float e = BilinearSample(*emission, tap.u, tap.v, 0);
          for (int c = 0; c < 3; ++c) out[c] += tap.rgb[c] * e;
        }
      }
  });
  return radiance;
}

}  // namespace toile::sim
