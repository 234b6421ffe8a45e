// Progress off a terminal: a silent phase still says it is working, "done" comes from Finish
// only, and work abandoned (an error return, an exception) ends "stopped".
#include "toile/core/progress.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <thread>

namespace toile {
namespace {

using namespace std::chrono_literals;

// What the bars made by `run` printed to a file.
template <typename Run>
std::string Printed(Run run) {
  std::FILE* out = std::tmpfile();
  run(out);
  std::fflush(out);
  std::rewind(out);
  std::string text;
  for (int c; (c = std::fgetc(out)) != EOF;) text += char(c);
  std::fclose(out);
  return text;
}

TEST(Progress, ASilentPhaseSaysItIsStillWorking) {
  const std::string text = Printed([](std::FILE* out) {
    ProgressBar bar("fitting", 10, out, 100ms);
    bar.SetDetail("the final refinement");
    std::this_thread::sleep_for(350ms);
    bar.Finish("3 poses");
  });
  EXPECT_NE(text.find("fitting: still working, 0/10"), std::string::npos) << text;
  EXPECT_NE(text.find(": the final refinement"), std::string::npos) << text;
  EXPECT_NE(text.find("fitting: done in "), std::string::npos) << text;
  EXPECT_NE(text.find(", 3 poses"), std::string::npos) << text;
}

TEST(Progress, DoneOnlyOnSuccess) {
  const std::string failed = Printed([](std::FILE* out) {
    ProgressBar bar("decoding", 4, out);
    bar.Update(2);
    bar.Stop("failed");
    bar.Finish();  // too late: the bar has ended
  });
  EXPECT_NE(failed.find("decoding: stopped after "), std::string::npos) << failed;
  EXPECT_NE(failed.find(": failed"), std::string::npos) << failed;
  EXPECT_EQ(failed.find("done"), std::string::npos) << failed;

  const std::string abandoned = Printed([](std::FILE* out) {
    try {
      ProgressBar bar("reading", 4, out);
      throw std::runtime_error("a lying file");
    } catch (const std::exception&) {
    }
  });
  EXPECT_NE(abandoned.find("reading: stopped after "), std::string::npos) << abandoned;
  EXPECT_EQ(abandoned.find("done"), std::string::npos) << abandoned;
}

}  // namespace
}  // namespace toile
