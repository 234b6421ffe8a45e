#include "toile/core/geometry.h"

#include <gtest/gtest.h>

#include <random>

namespace toile {
namespace {

using frame::Camera;
using frame::Projector;
using frame::World;

template <typename A, typename B>
concept Composable = requires(A a, B b) {
  a* b;
};

// Frames must check out at compile time: world_from_camera * camera_from_projector is a
// world_from_projector; world_from_camera * projector_from_world does not compile.
static_assert(Composable<Rigid3<World, Camera>, Rigid3<Camera, Projector>>);
static_assert(!Composable<Rigid3<World, Camera>, Rigid3<Projector, World>>);
static_assert(Composable<Rigid3<World, Camera>, Point3<Camera>>);
static_assert(!Composable<Rigid3<World, Camera>, Point3<World>>);
static_assert(std::same_as<decltype(Rigid3<World, Camera>() * Rigid3<Camera, Projector>()),
                           Rigid3<World, Projector>>);
static_assert(std::same_as<decltype(Rigid3<World, Camera>().Inverse()), Rigid3<Camera, World>>);

template <typename To, typename From>
Rigid3<To, From> RandomRigid(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Vector3d axis(n(rng), n(rng), n(rng));
  return Rigid3<To, From>::FromRodrigues(axis.normalized() * std::abs(n(rng)) * 1.3,
                                         Eigen::Vector3d(n(rng), n(rng), n(rng)) * 100);
}

TEST(Geometry, ComposeAndInvertMatchMatrices) {
  std::mt19937 rng(1);
  for (int trial = 0; trial < 100; ++trial) {
    auto world_from_camera = RandomRigid<World, Camera>(rng);
    auto camera_from_projector = RandomRigid<Camera, Projector>(rng);
    Rigid3<World, Projector> world_from_projector = world_from_camera * camera_from_projector;
    EXPECT_TRUE(world_from_projector.matrix().isApprox(
        world_from_camera.matrix() * camera_from_projector.matrix(), 1e-12));

    Point3<Projector> p(12.5, -3.25, 800);
    Point3<World> via_composition = world_from_projector * p;
    Point3<World> step_by_step = world_from_camera * (camera_from_projector * p);
    EXPECT_LT(Distance(via_composition, step_by_step), 1e-9);

    Rigid3<Camera, World> camera_from_world = world_from_camera.Inverse();
    Point3<Camera> q(1, 2, 3);
    EXPECT_LT(Distance(camera_from_world * (world_from_camera * q), q), 1e-12);
    auto identity = camera_from_world * world_from_camera;
    EXPECT_LT(identity.translation().norm(), 1e-12);
    EXPECT_LT(identity.rotation().angularDistance(Eigen::Quaterniond::Identity()), 1e-12);
  }
}

TEST(Geometry, VectorsRotateButDoNotTranslate) {
  Rigid3<World, Camera> world_from_camera(
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
      Eigen::Vector3d(10, 20, 30));
  Vector3<World> d = world_from_camera * Vector3<Camera>(1, 0, 0);
  EXPECT_NEAR(d.x(), 0, 1e-15);
  EXPECT_NEAR(d.y(), 1, 1e-15);
  EXPECT_NEAR(d.z(), 0, 1e-15);
  Point3<World> o = world_from_camera * Point3<Camera>(0, 0, 0);
  EXPECT_EQ(o.xyz, Eigen::Vector3d(10, 20, 30));
  EXPECT_EQ(world_from_camera.origin().xyz, o.xyz);
}

TEST(Geometry, RodriguesRoundTrip) {
  Eigen::Vector3d rvec(0.3, -0.2, 1.1), tvec(5, 6, 7);
  auto t = Rigid3<Camera, World>::FromRodrigues(rvec, tvec);
  EXPECT_TRUE(t.rodrigues().isApprox(rvec, 1e-12));
  EXPECT_EQ(t.translation(), tvec);
  auto identity = Rigid3<Camera, World>::FromRodrigues(Eigen::Vector3d::Zero(), tvec);
  EXPECT_TRUE(identity.rotation_matrix().isIdentity());
}

TEST(Geometry, DistancesBetweenTransforms) {
  auto a = Rigid3<Camera, World>::FromRodrigues({0, 0, 0}, {0, 0, 0});
  auto b = Rigid3<Camera, World>::FromRodrigues({0, 0, 0.01}, {0.1, 0, 0});
  EXPECT_NEAR(RotationAngle(a, b), 0.01, 1e-12);
  EXPECT_NEAR(TranslationDistance(a, b), 0.1, 1e-12);
}

TEST(Geometry, AzimuthElevation) {
  auto up = DirectionFromAzimuthElevation<World>(37, 90);
  EXPECT_NEAR(up.z(), 1, 1e-12);
  auto east = DirectionFromAzimuthElevation<World>(90, 0);
  EXPECT_NEAR(east.y(), 1, 1e-12);
  EXPECT_NEAR(east.norm(), 1, 1e-12);
}

}  // namespace
}  // namespace toile
