#include "toile/core/progress.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>

namespace toile {

namespace {
using Clock = std::chrono::steady_clock;
constexpr auto kTtyTick = std::chrono::milliseconds(250);
constexpr auto kLogLine = std::chrono::seconds(5);  // a line at most this often
}  // namespace

ProgressBar::ProgressBar(std::string label, int total, std::FILE* out,
                         std::chrono::milliseconds still_working)
    : label_(std::move(label)),
      total_(std::max(total, 1)),
      out_(out),
      tty_(::isatty(::fileno(out)) == 1),
      still_working_(still_working),
      start_(Clock::now()),
      last_(start_),
      ticker_([this](std::stop_token stop) { Tick(stop); }) {}

ProgressBar::~ProgressBar() { Stop(); }

void ProgressBar::Tick(std::stop_token stop) {
  std::unique_lock lock(mutex_);
  while (!stop.stop_requested()) {
    wake_.wait_for(lock, stop,
                   tty_ ? std::chrono::duration_cast<Clock::duration>(kTtyTick)
                        : std::chrono::duration_cast<Clock::duration>(still_working_),
                   [] { return false; });
    if (stop.stop_requested() || finished_) break;
    if (tty_ || Clock::now() - last_ >= still_working_) DrawLocked(true);
  }
}

void ProgressBar::DrawLocked(bool tick) {
  const auto now = Clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double fraction = std::clamp(double(done_) / total_, 0.0, 1.0);
  const double eta = done_ > 0 ? elapsed * (total_ - done_) / done_ : 0;
  if (tty_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(fraction * kWidth);
    const std::string bar = std::string(filled, '#') + std::string(kWidth - filled, '.');
    static constexpr char kSpinner[] = {'|', '/', '-', '\\'};
    if (tick) ++spin_;
    const std::string left = done_ > 0 && done_ < total_ ? fmt::format("{:.0f}s left", eta)
                                                         : fmt::format("{:.0f}s", elapsed);
    fmt::print(out_, "\r{} {} [{}] {}/{} {}  {:<40.40}", label_, kSpinner[spin_ % 4], bar, done_,
               total_, left, detail_);
  } else if (tick) {
    fmt::print(out_, "{}: still working, {}/{}, {:.0f}s elapsed{}{}\n", label_, done_, total_,
               elapsed, detail_.empty() ? "" : ": ", detail_);
    last_ = now;
  } else {
    fmt::print(out_, "{}: {}/{} ({:.0f}%), {:.0f}s elapsed, {:.0f}s left {}\n", label_, done_,
               total_, 100 * fraction, elapsed, eta, detail_);
    last_ = now;
  }
  std::fflush(out_);
}

void ProgressBar::Update(int done, std::string_view detail) {
  std::lock_guard lock(mutex_);
  if (finished_) return;
  done_ = done;
  detail_ = detail;
  if (tty_ || Clock::now() - last_ > kLogLine || done_ == total_) DrawLocked(false);
}

void ProgressBar::SetTotal(int total) {
  std::lock_guard lock(mutex_);
  total_ = total > 0 ? total : 1;
}

void ProgressBar::SetDetail(std::string_view detail) {
  std::lock_guard lock(mutex_);
  detail_ = detail;
}

void ProgressBar::End(std::string_view verb, std::string_view text) {
  {
    std::lock_guard lock(mutex_);
    if (finished_) return;
    finished_ = true;
  }
  ticker_.request_stop();
  if (ticker_.joinable()) ticker_.join();
  const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
  if (tty_) fmt::print(out_, "\r\033[K");
  fmt::print(out_, "{}: {} {:.1f}s{}\n", label_, verb, elapsed, text);
  std::fflush(out_);
}

void ProgressBar::Finish(std::string_view summary) {
  End("done in", summary.empty() ? std::string() : fmt::format(", {}", summary));
}

void ProgressBar::Stop(std::string_view why) {
  End("stopped after", why.empty() ? std::string() : fmt::format(": {}", why));
}

}  // namespace toile
