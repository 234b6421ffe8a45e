#include "toile/core/ray_scene.h"

#include <embree3/rtcore.h>
#include <tbb/parallel_for.h>

#include <vector>

namespace toile {

struct RayScene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
  unsigned Attach(RTCGeometry geom, unsigned mask = kAllMasks) {
    rtcSetGeometryMask(geom, mask);
    rtcCommitGeometry(geom);
    const unsigned id = rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
    return id;
  }
  float* Vertices(RTCGeometry geom, RTCFormat format, size_t stride, size_t count) {
    return static_cast<float*>(
        rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, format, stride, count));
  }
  // Vertex (i, j) of a w x h grid at point(i, j), rows in parallel.
  static void FillGrid(float* v, int w, int h, const GridPoint& point) {
    tbb::parallel_for(0, h, [&](int j) {
      for (int i = 0; i < w; ++i) {
        const Eigen::Vector3f p = point(i, j);
        float* out = v + 3 * (size_t(j) * w + i);
        out[0] = p.x();
        out[1] = p.y();
        out[2] = p.z();
      }
    });
  }
};

RayScene::RayScene(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RayScene::RayScene(RayScene&&) noexcept = default;
RayScene& RayScene::operator=(RayScene&&) noexcept = default;
RayScene::~RayScene() = default;

Result<RayScene> RayScene::Create(Options options) {
  auto impl = std::make_unique<Impl>();
  impl->device = rtcNewDevice("verbose=0");
  if (!impl->device) {
    return MakeError(ErrorCode::kInternal, "Embree: rtcNewDevice failed (error {})",
                     int(rtcGetDeviceError(nullptr)));
  }
  impl->scene = rtcNewScene(impl->device);
  if (options.high_quality) rtcSetSceneBuildQuality(impl->scene, RTC_BUILD_QUALITY_HIGH);
  if (options.robust) rtcSetSceneFlags(impl->scene, RTC_SCENE_FLAG_ROBUST);
  return RayScene(std::move(impl));
}

unsigned RayScene::AttachGrid(int w, int h, const GridPoint& point, unsigned mask) {
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_QUAD);
  float* v = impl_->Vertices(geom, RTC_FORMAT_FLOAT3, 3 * sizeof(float), size_t(w) * h);
  auto* index = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT4,
                              4 * sizeof(unsigned), size_t(w - 1) * (h - 1)));
  Impl::FillGrid(v, w, h, point);
  tbb::parallel_for(0, h - 1, [&](int j) {
    for (int i = 0; i + 1 < w; ++i) {
      unsigned* quad = index + 4 * (size_t(j) * (w - 1) + i);
      const unsigned base = unsigned(j * w + i);
      quad[0] = base;
      quad[1] = base + 1;
      quad[2] = base + 1 + unsigned(w);
      quad[3] = base + unsigned(w);
    }
  });
  return impl_->Attach(geom, mask);
}

Result<unsigned> RayScene::AttachGridTriangles(int w, int h, const GridPoint& point,
                                               std::span<const uint32_t> triangles) {
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  float* v = impl_->Vertices(geom, RTC_FORMAT_FLOAT3, 3 * sizeof(float), size_t(w) * h);
  auto* index = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                              3 * sizeof(uint32_t), triangles.size() / 3));
  if (!v || !index) {
    rtcReleaseGeometry(geom);
    return MakeError(ErrorCode::kInternal, "Embree: cannot allocate a mesh of {} x {} vertices", w,
                     h);
  }
  Impl::FillGrid(v, w, h, point);
  std::copy(triangles.begin(), triangles.end(), index);
  return impl_->Attach(geom);
}

unsigned RayScene::AttachQuad(const std::array<Eigen::Vector3d, 4>& corners) {
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_QUAD);
  impl_->Vertices(geom, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 4);
  auto* index = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT4, 4 * sizeof(unsigned), 1));
  for (unsigned k = 0; k < 4; ++k) index[k] = k;
  const unsigned id = impl_->Attach(geom);
  SetQuad(id, corners);
  return id;
}

void RayScene::SetQuad(unsigned id, const std::array<Eigen::Vector3d, 4>& corners) {
  RTCGeometry geom = rtcGetGeometry(impl_->scene, id);
  auto* v = static_cast<float*>(rtcGetGeometryBufferData(geom, RTC_BUFFER_TYPE_VERTEX, 0));
  for (int k = 0; k < 4; ++k)
    for (int c = 0; c < 3; ++c) v[3 * k + c] = static_cast<float>(corners[k][c]);
  rtcUpdateGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0);
  rtcCommitGeometry(geom);
}

unsigned RayScene::AttachSphere(const Eigen::Vector3f& centre, float radius) {
  RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
  impl_->Vertices(geom, RTC_FORMAT_FLOAT4, 4 * sizeof(float), 1);
  const unsigned id = impl_->Attach(geom);
  MoveSphere(id, centre, radius);
  return id;
}

void RayScene::MoveSphere(unsigned id, const Eigen::Vector3f& centre, float radius) {
  RTCGeometry geom = rtcGetGeometry(impl_->scene, id);
  auto* s = static_cast<float*>(rtcGetGeometryBufferData(geom, RTC_BUFFER_TYPE_VERTEX, 0));
  for (int i = 0; i < 3; ++i) s[i] = centre[i];
  s[3] = radius;
  rtcUpdateGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0);
  rtcCommitGeometry(geom);
}

void RayScene::Enable(unsigned id, bool enabled) {
  RTCGeometry geom = rtcGetGeometry(impl_->scene, id);
  if (enabled)
    rtcEnableGeometry(geom);
  else
    rtcDisableGeometry(geom);
}

Status RayScene::Commit(std::string_view what) {
  rtcCommitScene(impl_->scene);
  if (RTCError e = rtcGetDeviceError(impl_->device); e != RTC_ERROR_NONE)
    return MakeError(ErrorCode::kInternal, "Embree failed to build {} (error {})", what, int(e));
  return Ok();
}

namespace {

// The segment from `from` to `to` as a ray beyond `clearance` of `from` and short of `to` by
// 1e-5 of the length; none where the segment is no longer than the clearance.
struct SegmentRay {
  Eigen::Vector3f direction;
  float tnear, tfar;
  bool traced;
};
SegmentRay RayOfSegment(const Eigen::Vector3f& from, const Eigen::Vector3f& to, float clearance) {
  const Eigen::Vector3f d = to - from;
  const float length = d.norm();
  if (!(length > clearance)) return {Eigen::Vector3f::UnitZ(), 0, 0, false};
  return {d / length, clearance, length * (1 - 1e-5f), true};
}

}  // namespace

bool RayScene::Occluded(const Eigen::Vector3f& from, const Eigen::Vector3f& to, float clearance,
                        unsigned mask) const {
  const SegmentRay s = RayOfSegment(from, to, clearance);
  if (!s.traced) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray{};
  ray.org_x = from.x();
  ray.org_y = from.y();
  ray.org_z = from.z();
  ray.dir_x = s.direction.x();
  ray.dir_y = s.direction.y();
  ray.dir_z = s.direction.z();
  ray.tnear = s.tnear;
  ray.tfar = s.tfar;
  ray.mask = mask;
  rtcOccluded1(impl_->scene, &context, &ray);
  return ray.tfar < 0;
}

void RayScene::OccludedToward(std::span<const Eigen::Vector3f> from, const Eigen::Vector3f& to,
                              float clearance, unsigned mask, std::span<uint8_t> hidden) const {
  constexpr size_t kLanes = 8;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  for (size_t n0 = 0; n0 < from.size(); n0 += kLanes) {
    RTCRay8 rays{};
    int valid[kLanes] = {};
    const size_t lanes = std::min(kLanes, from.size() - n0);
    for (size_t l = 0; l < lanes; ++l) {
      const Eigen::Vector3f& o = from[n0 + l];
      const SegmentRay s = RayOfSegment(o, to, clearance);
      valid[l] = s.traced ? -1 : 0;
      rays.org_x[l] = o.x();
      rays.org_y[l] = o.y();
      rays.org_z[l] = o.z();
      rays.dir_x[l] = s.direction.x();
      rays.dir_y[l] = s.direction.y();
      rays.dir_z[l] = s.direction.z();
      rays.tnear[l] = s.tnear;
      rays.tfar[l] = s.tfar;
      rays.mask[l] = mask;
    }
    rtcOccluded8(valid, impl_->scene, &context, &rays);
    for (size_t l = 0; l < lanes; ++l) hidden[n0 + l] = valid[l] && rays.tfar[l] < 0;
  }
}

RTCScene RayScene::scene() const { return impl_->scene; }

}  // namespace toile
