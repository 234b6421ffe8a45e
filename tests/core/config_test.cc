#include "toile/core/config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "toile/core/validate.h"

namespace toile {
namespace {

using ::testing::HasSubstr;

enum class Shape { kRing, kSpiral };

}  // namespace

template <>
struct EnumNames<Shape> {
  static constexpr std::pair<Shape, std::string_view> kValues[] = {{Shape::kRing, "ring"},
                                                                   {Shape::kSpiral, "spiral"}};
};

namespace {

struct LampOptions {
  double intensity_w = 10;
  bool on = false;
  template <typename V>
  void Fields(V& v) {
    v("intensity_w", intensity_w);
    v("on", on);
  }
  Status Validate() const { return Check().Positive("intensity_w", intensity_w).Done(); }
};

struct PlanOptions {
  std::string name;
  int count = 64;
  Shape shape = Shape::kRing;
  std::vector<double> elevations_deg = {10, 30, 50};
  std::array<double, 3> offset_mm{0, 0, 0};
  std::optional<double> settle_ms;
  LampOptions lamp;

  template <typename V>
  void Fields(V& v) {
    v.Required("name", name);
    v("count", count);
    v("shape", shape);
    v("elevations_deg", elevations_deg);
    v("offset_mm", offset_mm);
    v("settle_ms", settle_ms);
    v("lamp", lamp);
  }
  Status Validate() const {
    Check check;
    check.InRange("count", count, 1, 10000);
    for (double e : elevations_deg) check.InRange("elevations_deg", e, 0.0, 90.0);
    return check.Nested("lamp", lamp.Validate()).Done();
  }
};

constexpr const char* kGood = R"(name: hemisphere
count: 32
shape: spiral
elevations_deg: [15, 45, 75]
offset_mm: [1, 2, 3.5]
settle_ms: 250
lamp:
  intensity_w: 5.5
  on: true
)";

TEST(Config, ReadsEveryFieldType) {
  auto plan = LoadConfigString<PlanOptions>(kGood, "plan.yaml");
  ASSERT_TRUE(plan) << plan.error().message();
  EXPECT_EQ(plan->name, "hemisphere");
  EXPECT_EQ(plan->count, 32);
  EXPECT_EQ(plan->shape, Shape::kSpiral);
  EXPECT_THAT(plan->elevations_deg, ::testing::ElementsAre(15, 45, 75));
  EXPECT_EQ(plan->offset_mm[2], 3.5);
  EXPECT_EQ(plan->settle_ms, 250);
  EXPECT_EQ(plan->lamp.intensity_w, 5.5);
  EXPECT_TRUE(plan->lamp.on);
}

TEST(Config, DefaultsStayWhenKeysAreAbsent) {
  auto plan = LoadConfigString<PlanOptions>("name: x\n", "plan.yaml");
  ASSERT_TRUE(plan) << plan.error().message();
  EXPECT_EQ(plan->count, 64);
  EXPECT_FALSE(plan->settle_ms.has_value());
  EXPECT_EQ(plan->lamp.intensity_w, 10);
}

TEST(Config, WrongTypeNamesKeyAndLine) {
  auto plan = LoadConfigString<PlanOptions>("name: x\ncount: many\n", "plan.yaml");
  ASSERT_FALSE(plan);
  EXPECT_THAT(plan.error().message(), HasSubstr("plan.yaml:2:"));
  EXPECT_THAT(plan.error().message(), HasSubstr("count"));
  EXPECT_THAT(plan.error().message(), HasSubstr("expected an integer, found 'many'"));
}

TEST(Config, WrongTypeInNestedSectionNamesDottedKeyAndLine) {
  auto plan = LoadConfigString<PlanOptions>("name: x\nlamp:\n  on: maybe\n", "plan.yaml");
  ASSERT_FALSE(plan);
  EXPECT_THAT(plan.error().message(), HasSubstr("plan.yaml:3:"));
  EXPECT_THAT(plan.error().message(), HasSubstr("lamp.on"));
  EXPECT_THAT(plan.error().message(), HasSubstr("expected true or false"));
}

TEST(Config, OutOfRangeValueNamesKeyLineAndConstraint) {
  auto plan = LoadConfigString<PlanOptions>("name: x\n\ncount: 0\n", "plan.yaml");
  ASSERT_FALSE(plan);
  EXPECT_THAT(plan.error().message(), HasSubstr("plan.yaml:3:"));
  EXPECT_THAT(plan.error().message(), HasSubstr("count = 0: must be in [1, 10000]"));
  EXPECT_EQ(plan.error().key(), "count");
}

TEST(Config, OutOfRangeNestedValueNamesDottedKeyAndItsLine) {
  auto plan =
      LoadConfigString<PlanOptions>("name: x\nlamp:\n  on: true\n  intensity_w: -2\n", "plan.yaml");
  ASSERT_FALSE(plan);
  EXPECT_THAT(plan.error().message(), HasSubstr("plan.yaml:4:"));
  EXPECT_THAT(plan.error().message(), HasSubstr("lamp.intensity_w = -2: must be > 0"));
  EXPECT_EQ(plan.error().key(), "lamp.intensity_w");
}

TEST(Config, UnknownKeyIsAnErrorWithItsLine) {
  auto plan =
      LoadConfigString<PlanOptions>("name: x\ncount: 3\nlamp:\n  intensity: 4\n", "plan.yaml");
  ASSERT_FALSE(plan);
  EXPECT_THAT(plan.error().message(), HasSubstr("plan.yaml:4:"));
  EXPECT_THAT(plan.error().message(), HasSubstr("unknown key 'lamp.intensity'"));
  EXPECT_THAT(plan.error().message(), HasSubstr("intensity_w"));  // lists the keys it knows
}

TEST(Config, AKeyTwiceInOneMappingIsRefusedWithItsLine) {
  auto top = LoadConfigString<PlanOptions>("name: x\ncount: 3\ncount: 4\n", "plan.yaml");
  ASSERT_FALSE(top);
  EXPECT_EQ(top.error().code(), ErrorCode::kParse);
  EXPECT_THAT(top.error().message(), HasSubstr("plan.yaml:3:1: key 'count' appears twice"));
  auto nested =
      LoadConfigString<PlanOptions>("name: x\nlamp:\n  on: true\n  on: false\n", "plan.yaml");
  ASSERT_FALSE(nested);
  EXPECT_THAT(nested.error().message(), HasSubstr("plan.yaml:4:3: key 'lamp.on' appears twice"));
  // The same key in two mappings is not a repetition.
  EXPECT_TRUE(LoadConfigString<PlanOptions>("name: x\nlamp: {on: true}\n", "plan.yaml"));
}

TEST(Config, AliasesThatExpandBeyondAnyConfigurationOrContainThemselvesAreRefused) {
  std::string text = "a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n";
  for (int i = 1; i < 9; ++i)
    text += fmt::format(
        "a{0}: &a{0} [*a{1}, *a{1}, *a{1}, *a{1}, *a{1}, *a{1}, *a{1}, *a{1}, *a{1}, *a{1}]\n", i,
        i - 1);
  auto expanded = ConfigNode::LoadString(text, "laughs.yaml");
  ASSERT_FALSE(expanded);
  EXPECT_THAT(expanded.error().message(), HasSubstr("laughs.yaml: more than"));
  auto itself = ConfigNode::LoadString("devices: &a [*a]\n", "itself.yaml");
  ASSERT_FALSE(itself);
  EXPECT_THAT(itself.error().message(), HasSubstr("an alias to itself?"));
}

TEST(Config, MissingRequiredKey) {
  auto plan = LoadConfigString<PlanOptions>("count: 3\n", "plan.yaml");
  ASSERT_FALSE(plan);
  EXPECT_THAT(plan.error().message(), HasSubstr("missing required key 'name'"));
}

TEST(Config, BadEnumListsTheChoices) {
  auto plan = LoadConfigString<PlanOptions>("name: x\nshape: square\n", "plan.yaml");
  ASSERT_FALSE(plan);
  EXPECT_THAT(plan.error().message(), HasSubstr("plan.yaml:2:"));
  EXPECT_THAT(plan.error().message(), HasSubstr("'square' is not one of: ring, spiral"));
}

TEST(Config, WrongListLength) {
  auto plan = LoadConfigString<PlanOptions>("name: x\noffset_mm: [1, 2]\n", "plan.yaml");
  ASSERT_FALSE(plan);
  EXPECT_THAT(plan.error().message(), HasSubstr("expected a list of 3 values, found 2"));
}

TEST(Config, IntegerOverflowAndNonFiniteNumbersAreRefused) {
  EXPECT_FALSE(LoadConfigString<PlanOptions>("name: x\ncount: 99999999999\n", "p"));
  EXPECT_FALSE(LoadConfigString<PlanOptions>("name: x\nlamp: {intensity_w: .nan}\n", "p"));
}

TEST(Config, SyntaxErrorNamesLine) {
  auto plan = LoadConfigString<PlanOptions>("name: x\ncount: [1, 2\n", "plan.yaml");
  ASSERT_FALSE(plan);
  EXPECT_EQ(plan.error().code(), ErrorCode::kParse);
  EXPECT_THAT(plan.error().message(), HasSubstr("plan.yaml:"));
}

TEST(Config, MissingFileNamesThePath) {
  auto plan = LoadConfigFile<PlanOptions>("/nonexistent/dir/plan.yaml");
  ASSERT_FALSE(plan);
  EXPECT_EQ(plan.error().code(), ErrorCode::kNotFound);
  EXPECT_THAT(plan.error().message(), HasSubstr("/nonexistent/dir/plan.yaml"));
}

TEST(Config, JsonSnapshotRoundTrips) {
  auto plan = LoadConfigString<PlanOptions>(kGood, "plan.yaml");
  ASSERT_TRUE(plan);
  nlohmann::json snapshot = ToJson(*plan);
  EXPECT_EQ(snapshot["shape"], "spiral");
  EXPECT_EQ(snapshot["lamp"]["intensity_w"], 5.5);
  auto node = ConfigNode::FromJson(snapshot, "<snapshot>");
  ASSERT_TRUE(node);
  auto again = ReadConfig<PlanOptions>(*node);
  ASSERT_TRUE(again) << again.error().message();
  EXPECT_EQ(ToJson(*again), snapshot);
  // And back to YAML text.
  auto from_yaml = LoadConfigString<PlanOptions>(JsonToYaml(snapshot), "<yaml>");
  ASSERT_TRUE(from_yaml) << from_yaml.error().message();
  EXPECT_EQ(ToJson(*from_yaml), snapshot);
}

}  // namespace
}  // namespace toile
