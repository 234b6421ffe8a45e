#include "toile/core/log.h"

#include <gtest/gtest.h>

namespace toile {
namespace {

TEST(Log, LevelsApplyPerLogger) {
  ASSERT_TRUE(SetLogLevels("warn,test.a=debug"));
  EXPECT_EQ(Logger("test.a")->level(), spdlog::level::debug);
  EXPECT_EQ(Logger("test.b")->level(), spdlog::level::warn);
  ASSERT_TRUE(SetLogLevels("info"));
  EXPECT_EQ(Logger("test.a")->level(), spdlog::level::info);
  EXPECT_EQ(Logger("test.a").get(), Logger("test.a").get());
}

TEST(Log, ALevelSetsTheLoggersBelowItUnlessTheyAreNamed) {
  ASSERT_TRUE(SetLogLevels("warn,test=debug,test.c.d=error"));
  EXPECT_EQ(Logger("test.c")->level(), spdlog::level::debug);
  EXPECT_EQ(Logger("test.c.e")->level(), spdlog::level::debug);
  EXPECT_EQ(Logger("test.c.d")->level(), spdlog::level::err);
  EXPECT_EQ(Logger("test.c.d.f")->level(), spdlog::level::err);
  EXPECT_EQ(Logger("tests")->level(), spdlog::level::warn);  // a prefix of the name, not of a part
  ASSERT_TRUE(SetLogLevels("info"));
}

TEST(Log, BadSpecNamesThePart) {
  auto status = SetLogLevels("info,sim=loud");
  ASSERT_FALSE(status);
  EXPECT_NE(status.error().message().find("'loud'"), std::string::npos);
  EXPECT_FALSE(SetLogLevels("=debug"));
}

}  // namespace
}  // namespace toile
