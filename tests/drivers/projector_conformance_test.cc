// The Projector contract, run over every projector: the simulated one, the display projector on
// an X server of its own (Xvfb), and the LightCrafter through the emulated DLPC350 (its patterns
// on the same Xvfb). A new projector driver adds its rig to kProjectors and gets the contract: a
// sequence of its size prepared, one of another size refused; each pattern shown and reported,
// a solid level reported as no pattern; a pattern it does not hold refused; a stop request
// honoured; a reconnected projector showing again.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>

#include "display/display_projector.h"
#include "dlpc350.h"
#include "lightcrafter/lightcrafter.h"
#include "small_world.h"
#include "toile/sim/devices.h"
#include "toile/sim/rig.h"
#include "xvfb.h"

namespace toile::drivers {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;

constexpr int kWidth = 256, kHeight = 160;

// A projector under test, with whatever it draws on kept alive (declared first: it outlives the
// projector).
struct ProjectorRig {
  std::shared_ptr<void> peer;
  std::unique_ptr<Projector> projector;
};

Result<ProjectorRig> SimRig() {
  TOILE_ASSIGN_OR_RETURN(sim::SimRigOptions rig, sim::LoadSimRig(testing::kSmallRigPath));
  TOILE_ASSIGN_OR_RETURN(std::shared_ptr<sim::SimWorld> world, sim::SimWorld::Create(rig));
  ProjectorRig out;
  out.projector = std::make_unique<sim::SimProjector>(
      world, sim::SimDeviceOptions{"sim", testing::kSmallRigPath, "PROJ", {}});
  out.peer = world;
  return out;
}

// An X server of the rig's own, DISPLAY pointing at it.
Result<std::shared_ptr<testing::Xvfb>> Screen() {
  auto xvfb = std::make_shared<testing::Xvfb>(kWidth, kHeight);
  if (xvfb->display().empty())
    return MakeError(ErrorCode::kNotFound, "Xvfb did not start (scripts/install-deps)");
  setenv("DISPLAY", xvfb->display().c_str(), 1);
  return xvfb;
}

Result<ProjectorRig> DisplayRig() {
  ProjectorRig out;
  TOILE_ASSIGN_OR_RETURN(out.peer, Screen());
  DisplayProjectorOptions options;
  options.width = kWidth;
  options.height = kHeight;
  TOILE_ASSIGN_OR_RETURN(out.projector, DisplayProjector::Open(options));
  return out;
}

Result<ProjectorRig> LightCrafterRig() {
  ProjectorRig out;
  TOILE_ASSIGN_OR_RETURN(out.peer, Screen());
  TOILE_ASSIGN_OR_RETURN(out.projector,
                         LightCrafterProjector::Open({}, std::make_unique<sim::EmulatedDlpc350>()));
  return out;
}

struct Implementation {
  const char* name;
  Result<ProjectorRig> (*make)();
};

const Implementation kProjectors[] = {
    {"sim", SimRig}, {"display", DisplayRig}, {"lightcrafter", LightCrafterRig}};

// `n` patterns of `width` x `height`, each a different level.
PatternSequence Levels(int width, int height, int n) {
  PatternSequence sequence{"levels", {}};
  for (int k = 0; k < n; ++k)
    sequence.patterns.emplace_back(width, height, 1, uint8_t(40 * k + 20));
  return sequence;
}

class ProjectorContract : public ::testing::TestWithParam<Implementation> {
 protected:
  void SetUp() override {
    auto made = GetParam().make();
    ASSERT_TRUE(made) << GetParam().name << ": " << made.error().message();
    rig_ = std::move(*made);
    const ProjectorCapabilities caps = projector().Capabilities();
    ASSERT_GT(caps.width, 0);
    ASSERT_GT(caps.height, 0);
    ASSERT_TRUE(projector().Prepare(Levels(caps.width, caps.height, 3), 5s));
  }
  Projector& projector() { return *rig_.projector; }
  ProjectorRig rig_;
};

TEST_P(ProjectorContract, ASequenceOfAnotherSizeIsRefused) {
  const ProjectorCapabilities caps = projector().Capabilities();
  auto refused = projector().Prepare(Levels(caps.width / 2, caps.height, 2), 5s);
  ASSERT_FALSE(refused) << "a sequence of half its width was prepared";
  EXPECT_TRUE(projector().Show(2, 5s)) << "the prepared sequence is kept";
}

TEST_P(ProjectorContract, EachPatternShownIsReportedAndASolidLevelIsNoPattern) {
  for (int k : {2, 0, 1}) {
    ASSERT_TRUE(projector().Show(k, 5s)) << "pattern " << k;
    EXPECT_EQ(projector().Showing(), k);
  }
  ASSERT_TRUE(projector().ShowSolid(255, 5s));
  EXPECT_FALSE(projector().Showing());
  auto missing = projector().Show(3, 5s);
  ASSERT_FALSE(missing) << "pattern 3 of a sequence of 3 was shown";
  EXPECT_FALSE(projector().Showing()) << "a refusal changes nothing";
}

TEST_P(ProjectorContract, AStopRequestedEndsAShowAsCancelled) {
  std::stop_source stop;
  stop.request_stop();
  auto shown = projector().Show(1, 5s, stop.get_token());
  ASSERT_FALSE(shown);
  EXPECT_EQ(shown.error().code(), ErrorCode::kCancelled) << shown.error().message();
  EXPECT_TRUE(projector().Show(1, 5s)) << "and it shows after it";
}

TEST_P(ProjectorContract, AReconnectedProjectorShowsAgain) {
  ASSERT_TRUE(projector().Show(0, 5s));
  ASSERT_TRUE(projector().Reconnect(10s));
  EXPECT_TRUE(projector().CheckHealth());
  ASSERT_TRUE(projector().Show(2, 5s));
  EXPECT_EQ(projector().Showing(), 2);
  EXPECT_EQ(projector().Identity().driver, GetParam().name);
}

INSTANTIATE_TEST_SUITE_P(Projectors, ProjectorContract, ::testing::ValuesIn(kProjectors),
                         [](const auto& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace toile::drivers
