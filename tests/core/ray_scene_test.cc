#include "toile/core/ray_scene.h"

#include <gtest/gtest.h>

#include <vector>

namespace toile {
namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;

// A 4 x 4 grid of unit cells at z = height(i, j).
RayScene::GridPoint Grid(float height) {
  return [height](int i, int j) { return Vector3f(float(i), float(j), height); };
}

TEST(RayScene, AGridOccludesTheSegmentsThroughItAndOnlyThose) {
  auto scene = RayScene::Create({});
  ASSERT_TRUE(scene) << scene.error().message();
  scene->AttachGrid(4, 4, Grid(0), 1);
  ASSERT_TRUE(scene->Commit("the test grid"));
  EXPECT_TRUE(scene->Occluded({1.5f, 1.5f, 1}, {1.5f, 1.5f, -1}, 1e-3f));
  EXPECT_FALSE(scene->Occluded({1.5f, 1.5f, 1}, {1.5f, 1.5f, 0.1f}, 1e-3f));   // stops short
  EXPECT_FALSE(scene->Occluded({5, 5, 1}, {5, 5, -1}, 1e-3f));                 // beside the grid
  EXPECT_FALSE(scene->Occluded({1.5f, 1.5f, 1}, {1.5f, 1.5f, -1}, 1e-3f, 2));  // another mask
  // A segment from the surface itself clears it by the clearance.
  EXPECT_FALSE(scene->Occluded({1.5f, 1.5f, 0}, {1.5f, 1.5f, 1}, 1e-3f));
}

// The packets answer as the single rays do, for any count of segments (not only whole packets
// of 8), and a segment no longer than the clearance is hidden by nothing.
TEST(RayScene, SegmentsTowardOnePointAnswerAsEachAlone) {
  auto scene = RayScene::Create({});
  ASSERT_TRUE(scene);
  // A ridge along y at x in [1, 2], 1 high, on a flat floor.
  scene->AttachGrid(4, 4, [](int i, int j) {
    return Vector3f(float(i), float(j), i == 1 || i == 2 ? 1.f : 0.f);
  });
  ASSERT_TRUE(scene->Commit("the test ridge"));
  const Vector3f lamp(3.5f, 1.5f, 1.2f);
  std::vector<Vector3f> from;
  for (int n = 0; n < 21; ++n) from.emplace_back(0.1f + 0.15f * n, 1.5f, 0.05f);
  from.push_back(lamp + Vector3f(0, 0, -5e-4f));  // shorter than the clearance
  std::vector<uint8_t> hidden(from.size(), 7);
  scene->OccludedToward(from, lamp, 1e-3f, RayScene::kAllMasks, hidden);
  int hidden_count = 0;
  for (size_t n = 0; n < from.size(); ++n) {
    EXPECT_EQ(bool(hidden[n]), scene->Occluded(from[n], lamp, 1e-3f)) << n;
    hidden_count += hidden[n];
  }
  EXPECT_GT(hidden_count, 0);   // behind the ridge
  EXPECT_LT(hidden_count, 21);  // beyond it, towards the lamp
  EXPECT_EQ(hidden.back(), 0);
  EXPECT_FALSE(scene->Occluded(lamp, lamp, 1e-3f));  // no direction at all
}

TEST(RayScene, ARobustSceneLetsNoRayThroughASharedVertex) {
  auto scene = RayScene::Create({.robust = true});
  ASSERT_TRUE(scene);
  scene->AttachGrid(4, 4, Grid(0));
  ASSERT_TRUE(scene->Commit("the test grid"));
  // Straight through the vertex that four quads share, and along a shared edge.
  EXPECT_TRUE(scene->Occluded({2, 2, 1}, {2, 2, -1}, 1e-3f));
  EXPECT_TRUE(scene->Occluded({2, 1.5f, 1}, {2, 1.5f, -1}, 1e-3f));
}

TEST(RayScene, QuadsAndSpheresMoveAndAreEnabledAndDisabled) {
  auto scene = RayScene::Create({.high_quality = true});
  ASSERT_TRUE(scene);
  const unsigned quad = scene->AttachQuad(
      {Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(1, 1, 0), Vector3d(0, 1, 0)});
  const unsigned sphere = scene->AttachSphere({10, 0, 0}, 1);
  ASSERT_TRUE(scene->Commit("the test targets"));
  EXPECT_TRUE(scene->Occluded({0.5f, 0.5f, 1}, {0.5f, 0.5f, -1}, 1e-3f));
  EXPECT_TRUE(scene->Occluded({10, 0, 5}, {10, 0, -5}, 1e-3f));

  scene->SetQuad(quad,
                 {Vector3d(5, 5, 0), Vector3d(6, 5, 0), Vector3d(6, 6, 0), Vector3d(5, 6, 0)});
  scene->MoveSphere(sphere, {20, 0, 0}, 0.5f);
  ASSERT_TRUE(scene->Commit("the test targets"));
  EXPECT_FALSE(scene->Occluded({0.5f, 0.5f, 1}, {0.5f, 0.5f, -1}, 1e-3f));
  EXPECT_TRUE(scene->Occluded({5.5f, 5.5f, 1}, {5.5f, 5.5f, -1}, 1e-3f));
  EXPECT_FALSE(scene->Occluded({10, 0, 5}, {10, 0, -5}, 1e-3f));
  EXPECT_TRUE(scene->Occluded({20, 0, 5}, {20, 0, -5}, 1e-3f));
  EXPECT_FALSE(scene->Occluded({20.6f, 0, 5}, {20.6f, 0, -5}, 1e-3f));  // beyond the new radius

  scene->Enable(quad, false);
  scene->Enable(sphere, false);
  ASSERT_TRUE(scene->Commit("the test targets"));
  EXPECT_FALSE(scene->Occluded({5.5f, 5.5f, 1}, {5.5f, 5.5f, -1}, 1e-3f));
  EXPECT_FALSE(scene->Occluded({20, 0, 5}, {20, 0, -5}, 1e-3f));
  scene->Enable(quad, true);
  ASSERT_TRUE(scene->Commit("the test targets"));
  EXPECT_TRUE(scene->Occluded({5.5f, 5.5f, 1}, {5.5f, 5.5f, -1}, 1e-3f));
}

TEST(RayScene, AGridOfTrianglesCoversWhatItsTrianglesCover) {
  auto scene = RayScene::Create({.robust = false});
  ASSERT_TRUE(scene);
  // Only the first cell's lower-left triangle of a 3 x 3 grid.
  const std::vector<uint32_t> triangles = {0, 1, 3};
  ASSERT_TRUE(scene->AttachGridTriangles(3, 3, Grid(2), triangles));
  ASSERT_TRUE(scene->Commit("the test mesh"));
  EXPECT_TRUE(scene->Occluded({0.25f, 0.25f, 3}, {0.25f, 0.25f, 0}, 1e-3f));
  EXPECT_FALSE(scene->Occluded({0.75f, 0.75f, 3}, {0.75f, 0.75f, 0}, 1e-3f));
  EXPECT_FALSE(scene->Occluded({1.5f, 1.5f, 3}, {1.5f, 1.5f, 0}, 1e-3f));
}

TEST(RayScene, AnEmptySceneOccludesNothing) {
  auto scene = RayScene::Create({});
  ASSERT_TRUE(scene);
  ASSERT_TRUE(scene->Commit("the empty scene"));
  EXPECT_FALSE(scene->Occluded({0, 0, 1}, {0, 0, -1}, 1e-3f));
}

}  // namespace
}  // namespace toile
