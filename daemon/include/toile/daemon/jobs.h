// toiled's processing jobs: a bounded pool of worker threads, each job with its progress (the
// stage it is in and how far that stage is) and its cancellation. A full queue refuses new work
// (kBusy) rather than growing without bound; destroying the pool cancels what runs and drops
// what waits.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include "toile/core/config.h"
#include "toile/daemon/stages.h"

namespace toile::daemon {

enum class JobState { kQueued, kRunning, kSucceeded, kFailed, kCancelled };

}  // namespace toile::daemon

template <>
struct toile::EnumNames<toile::daemon::JobState> {
  static constexpr std::pair<toile::daemon::JobState, std::string_view> kValues[] = {
      {toile::daemon::JobState::kQueued, "queued"},
      {toile::daemon::JobState::kRunning, "running"},
      {toile::daemon::JobState::kSucceeded, "succeeded"},
      {toile::daemon::JobState::kFailed, "failed"},
      {toile::daemon::JobState::kCancelled, "cancelled"}};
};

namespace toile::daemon {

struct JobInfo {
  uint64_t id = 0;
  std::string name;
  JobState state = JobState::kQueued;
  std::string stage;        // the stage under way (or the last one)
  int stage_index = 0;      // 1-based; 0 before the first
  int stages = 0;           // how many the job has
  int done = 0, total = 0;  // within the stage
  std::string error;        // failed or cancelled: why
  double seconds = 0;       // running time so far, or in all once ended

  bool Ended() const {
    return state == JobState::kSucceeded || state == JobState::kFailed ||
           state == JobState::kCancelled;
  }
};

// What a running job sees: its stop token, and where it reports its stage and progress.
class JobContext {
 public:
  std::stop_token stop() const { return stop_; }
  // Begins stage `index` (1-based) of `count`.
  void BeginStage(std::string name, int index, int count);
  void Progress(int done, int total);
  // The stage's progress and stop token, for the stage functions (stages.h).
  StageControl Control();

 private:
  friend class JobPool;
  JobContext(class JobPool* pool, uint64_t id, std::stop_token stop)
      : pool_(pool), id_(id), stop_(std::move(stop)) {}
  JobPool* pool_;
  uint64_t id_;
  std::stop_token stop_;
};

struct JobPoolOptions {
  int workers = 1;       // jobs running at once (each stage is itself parallel)
  int max_pending = 16;  // jobs waiting beyond those; more are refused

  template <typename V>
  void Fields(V& v) {
    v("workers", workers);
    v("max_pending", max_pending);
  }
  Status Validate() const;
};

class JobPool {
 public:
  using Work = std::function<Status(JobContext&)>;
  // Called on every change of a job (queued, started, stage, progress, ended), from the worker
  // threads and from the callers of Submit and Cancel, outside the pool's lock.
  using Listener = std::function<void(const JobInfo&)>;

  explicit JobPool(JobPoolOptions options, Listener listener = {});
  ~JobPool();
  JobPool(const JobPool&) = delete;
  JobPool& operator=(const JobPool&) = delete;

  // Queues `work`; kBusy when max_pending jobs already wait.
  Result<uint64_t> Submit(std::string name, Work work);
  // A queued job ends cancelled at once; a running one is asked to stop (its stage returns
  // kCancelled at its next check). kNotFound for an unknown id; an ended job is left as it is.
  Status Cancel(uint64_t id);
  Result<JobInfo> Info(uint64_t id) const;
  std::vector<JobInfo> List() const;
  // Blocks until the job has ended.
  Result<JobInfo> Wait(uint64_t id);

 private:
  friend class JobContext;
  struct Job {
    JobInfo info;
    Work work;
    std::stop_source stop;
    std::chrono::steady_clock::time_point started;
  };
  void Worker(std::stop_token shutdown);
  void Update(uint64_t id, const std::function<void(JobInfo&)>& change);
  void Notify(const JobInfo& info);

  JobPoolOptions options_;
  Listener listener_;
  mutable std::mutex mutex_;
  std::condition_variable_any changed_;
  std::map<uint64_t, std::shared_ptr<Job>> jobs_;
  std::deque<uint64_t> queue_;
  uint64_t next_id_ = 1;
  std::vector<std::jthread> workers_;
};

}  // namespace toile::daemon
