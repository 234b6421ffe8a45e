// SerialWorker: tasks run one at a time, in order, on one thread that outlives them; a failing
// or throwing task's error comes back from Wait; the destructor waits for the task in hand.
#include "toile/core/serial_worker.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <set>
#include <stdexcept>
#include <vector>

namespace toile {
namespace {

using ::testing::HasSubstr;
using namespace std::chrono_literals;

TEST(SerialWorker, RunsTasksInOrderOnOneThreadBesideTheCaller) {
  SerialWorker worker;
  EXPECT_TRUE(worker.Wait()) << "nothing started: Ok";
  std::vector<int> order;
  std::set<std::thread::id> threads;
  for (int i = 0; i < 50; ++i) {
    ASSERT_TRUE(worker.Wait());
    worker.Start([&, owned = std::make_unique<int>(i)]() -> Status {  // move-only captures
      order.push_back(*owned);
      threads.insert(std::this_thread::get_id());
      return Ok();
    });
  }
  ASSERT_TRUE(worker.Wait());
  ASSERT_EQ(order.size(), 50u);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(order[size_t(i)], i);
  ASSERT_EQ(threads.size(), 1u);
  EXPECT_NE(*threads.begin(), std::this_thread::get_id());
}

TEST(SerialWorker, ATaskRunsWhileTheCallerGoesOnAndItsErrorComesBackOnce) {
  SerialWorker worker;
  std::atomic<bool> release{false}, ran{false};
  worker.Start([&]() -> Status {
    while (!release) std::this_thread::sleep_for(1ms);
    ran = true;
    return MakeError(ErrorCode::kDiskFull, "frame 7: no space left");
  });
  EXPECT_FALSE(ran) << "Start does not wait for the task";
  release = true;
  auto result = worker.Wait();
  ASSERT_FALSE(result);
  EXPECT_EQ(result.error().code(), ErrorCode::kDiskFull);
  EXPECT_TRUE(worker.Wait()) << "an error is returned once";

  worker.Start([]() -> Status { throw std::runtime_error("bad frame"); });
  auto thrown = worker.Wait();
  ASSERT_FALSE(thrown);
  EXPECT_EQ(thrown.error().code(), ErrorCode::kInternal);
  EXPECT_THAT(thrown.error().message(), HasSubstr("bad frame"));
  worker.Start([] { return Ok(); });
  EXPECT_TRUE(worker.Wait()) << "the thread survives a task that threw";
}

TEST(SerialWorker, TheDestructorWaitsForTheTaskInHand) {
  std::atomic<bool> done{false};
  {
    SerialWorker worker;
    worker.Start([&]() -> Status {
      std::this_thread::sleep_for(100ms);
      done = true;
      return Ok();
    });
  }
  EXPECT_TRUE(done);
}

}  // namespace
}  // namespace toile
