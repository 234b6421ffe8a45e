#include "toile/core/serial_worker.h"

#include <exception>

namespace toile {

SerialWorker::SerialWorker() : thread_([this](std::stop_token stop) { Loop(stop); }) {}

SerialWorker::~SerialWorker() {
  {
    std::unique_lock lock(mutex_);
    WaitIdle(lock);
  }
  thread_.request_stop();
  thread_.join();
}

void SerialWorker::WaitIdle(std::unique_lock<std::mutex>& lock) {
  wake_.wait(lock, [&] { return !task_ && !running_; });
}

void SerialWorker::Start(std::move_only_function<Status()> task) {
  std::unique_lock lock(mutex_);
  WaitIdle(lock);
  task_ = std::move(task);
  result_.reset();
  wake_.notify_all();
}

Status SerialWorker::Wait() {
  std::unique_lock lock(mutex_);
  WaitIdle(lock);
  Status result = result_.value_or(Ok());
  result_.reset();
  return result;
}

void SerialWorker::Loop(std::stop_token stop) {
  std::unique_lock lock(mutex_);
  while (wake_.wait(lock, stop, [&] { return static_cast<bool>(task_); })) {
    std::move_only_function<Status()> task = std::move(task_);
    task_ = nullptr;
    running_ = true;
    lock.unlock();
    Status result = [&]() -> Status {
      try {
        return task();
      } catch (const std::exception& e) {
        return MakeError(ErrorCode::kInternal, "a background task failed: {}", e.what());
      } catch (...) {
        return MakeError(ErrorCode::kInternal, "a background task failed");
      }
    }();
    lock.lock();
    running_ = false;
    result_ = std::move(result);
    wake_.notify_all();
  }
}

}  // namespace toile
