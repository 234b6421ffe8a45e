#include "toile/daemon/jobs.h"

#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::daemon {

void JobContext::BeginStage(std::string name, int index, int count) {
  pool_->Update(id_, [&](JobInfo& info) {
    info.stage = std::move(name);
    info.stage_index = index;
    info.stages = count;
    info.done = info.total = 0;
  });
}

void JobContext::Progress(int done, int total) {
  pool_->Update(id_, [&](JobInfo& info) {
    info.done = done;
    info.total = total;
  });
}

StageControl JobContext::Control() {
  return {[this](int done, int total) { Progress(done, total); }, stop_};
}

Status JobPoolOptions::Validate() const {
  return Check()
      .InRange("workers", workers, 1, 64)
      .InRange("max_pending", max_pending, 0, 10000)
      .Done();
}

JobPool::JobPool(JobPoolOptions options, Listener listener)
    : options_(options), listener_(std::move(listener)) {
  for (int i = 0; i < std::max(1, options_.workers); ++i)
    workers_.emplace_back([this](std::stop_token shutdown) { Worker(shutdown); });
}

JobPool::~JobPool() {
  {
    std::lock_guard lock(mutex_);
    for (auto& [id, job] : jobs_) {
      job->stop.request_stop();
      if (job->info.state == JobState::kQueued) {
        job->info.state = JobState::kCancelled;
        job->info.error = "the pool was shut down before it started";
      }
    }
    queue_.clear();
  }
  for (auto& worker : workers_) worker.request_stop();
  changed_.notify_all();
  workers_.clear();  // joins
}

Result<uint64_t> JobPool::Submit(std::string name, Work work) {
  JobInfo info;
  {
    std::lock_guard lock(mutex_);
    if (static_cast<int>(queue_.size()) >= options_.max_pending) {
      return MakeError(ErrorCode::kBusy,
                       "job '{}' refused: {} jobs already wait (processing.jobs.max_pending); "
                       "wait for one to end or cancel one",
                       name, queue_.size());
    }
    auto job = std::make_shared<Job>();
    job->info.id = next_id_++;
    job->info.name = std::move(name);
    job->work = std::move(work);
    info = job->info;
    jobs_.emplace(info.id, job);
    queue_.push_back(info.id);
  }
  changed_.notify_all();
  Notify(info);
  return info.id;
}

Status JobPool::Cancel(uint64_t id) {
  JobInfo info;
  {
    std::lock_guard lock(mutex_);
    auto it = jobs_.find(id);
    if (it == jobs_.end()) return MakeError(ErrorCode::kNotFound, "no job {}", id);
    Job& job = *it->second;
    if (job.info.Ended()) return Ok();
    job.stop.request_stop();
    if (job.info.state != JobState::kQueued) return Ok();  // the worker ends it
    std::erase(queue_, id);
    job.info.state = JobState::kCancelled;
    job.info.error = "cancelled before it started";
    info = job.info;
  }
  changed_.notify_all();
  Notify(info);
  return Ok();
}

Result<JobInfo> JobPool::Info(uint64_t id) const {
  std::lock_guard lock(mutex_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return MakeError(ErrorCode::kNotFound, "no job {}", id);
  JobInfo info = it->second->info;
  if (info.state == JobState::kRunning)
    info.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - it->second->started)
            .count();
  return info;
}

std::vector<JobInfo> JobPool::List() const {
  std::vector<JobInfo> out;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [id, job] : jobs_) out.push_back(job->info);
  }
  return out;
}

Result<JobInfo> JobPool::Wait(uint64_t id) {
  std::unique_lock lock(mutex_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return MakeError(ErrorCode::kNotFound, "no job {}", id);
  std::shared_ptr<Job> job = it->second;
  changed_.wait(lock, [&] { return job->info.Ended(); });
  return job->info;
}

void JobPool::Worker(std::stop_token shutdown) {
  auto log = Logger("daemon.jobs");
  while (true) {
    std::shared_ptr<Job> job;
    {
      std::unique_lock lock(mutex_);
      if (!changed_.wait(lock, shutdown, [&] { return !queue_.empty(); })) return;
      job = jobs_.at(queue_.front());
      queue_.pop_front();
      job->info.state = JobState::kRunning;
      job->started = std::chrono::steady_clock::now();
    }
    Notify(job->info);
    log->info("job {} '{}' started", job->info.id, job->info.name);
    JobContext context(this, job->info.id, job->stop.get_token());
    Status status = [&]() -> Status {
      try {
        return job->work(context);
      } catch (const std::exception& e) {
        return MakeError(ErrorCode::kInternal, "job '{}' threw: {}", job->info.name, e.what());
      } catch (...) {
        return MakeError(ErrorCode::kInternal, "job '{}' threw an unknown exception",
                         job->info.name);
      }
    }();
    JobInfo info;
    {
      std::lock_guard lock(mutex_);
      job->info.seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - job->started).count();
      job->info.state = status                                           ? JobState::kSucceeded
                        : status.error().code() == ErrorCode::kCancelled ? JobState::kCancelled
                                                                         : JobState::kFailed;
      if (!status) job->info.error = status.error().message();
      job->work = nullptr;
      info = job->info;
    }
    changed_.notify_all();
    Notify(info);
    if (status)
      log->info("job {} '{}' done in {:.1f} s", info.id, info.name, info.seconds);
    else
      log->log(info.state == JobState::kCancelled ? spdlog::level::warn : spdlog::level::err,
               "job {} '{}' {}: {}", info.id, info.name, EnumToString(info.state), info.error);
  }
}

void JobPool::Update(uint64_t id, const std::function<void(JobInfo&)>& change) {
  JobInfo info;
  {
    std::lock_guard lock(mutex_);
    auto it = jobs_.find(id);
    if (it == jobs_.end()) return;
    change(it->second->info);
    info = it->second->info;
  }
  Notify(info);
}

void JobPool::Notify(const JobInfo& info) {
  if (listener_) listener_(info);
}

}  // namespace toile::daemon
