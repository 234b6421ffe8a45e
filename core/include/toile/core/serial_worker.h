// One task at a time on a thread that lives as long as the object: work done beside a loop (a
// frame written while the next is captured) without a thread a task. A thread a task costs its
// creation every frame, and OpenCV keeps thread-local data of every thread that called it
// (~700 bytes each) for the life of the process: a long scan's memory grew with its frames.
#pragma once

#include <condition_variable>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>

#include "toile/core/error.h"

namespace toile {

class SerialWorker {
 public:
  SerialWorker();
  ~SerialWorker();  // waits for the task in hand
  SerialWorker(const SerialWorker&) = delete;
  SerialWorker& operator=(const SerialWorker&) = delete;

  // Runs `task` on the worker's thread, after waiting for the one before (whose result is
  // then lost: collect it with Wait first). A task that throws ends as an error.
  void Start(std::move_only_function<Status()> task);
  // Waits for the task started last and returns its result; Ok when there is none.
  Status Wait();

 private:
  void Loop(std::stop_token stop);
  void WaitIdle(std::unique_lock<std::mutex>& lock);

  std::mutex mutex_;
  std::condition_variable_any wake_;
  std::move_only_function<Status()> task_;  // the task to run, until the thread takes it
  bool running_ = false;                    // the thread is running a task
  std::optional<Status> result_;            // the last task's, until Wait collects it
  std::jthread thread_;                     // last: started once the members above exist
};

}  // namespace toile
