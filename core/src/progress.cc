#include "toile/core/progress.h"

#include <unistd.h>

#include <algorithm>

#include <fmt/format.h>

namespace toile {

ProgressBar::ProgressBar(std::string label, int total, std::FILE* out)
    : label_(std::move(label)), total_(std::max(total, 1)), out_(out), tty_(::isatty(::fileno(out)) == 1) {
  start_ = last_ = std::chrono::steady_clock::now();
}

ProgressBar::~ProgressBar() {
  if (!finished_) Finish();
}

void ProgressBar::Update(int done, std::string_view detail) {
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double fraction = std::clamp(double(done) / total_, 0.0, 1.0);
  const double eta = done > 0 ? elapsed * (total_ - done) / done : 0;
  if (tty_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(fraction * kWidth);
    std::string bar = std::string(filled, '#') + std::string(kWidth - filled, '.');
    fmt::print(out_, "\r{} [{}] {}/{} {:.0f}s left  {:<32.32}", label_, bar, done, total_, eta, detail);
    std::fflush(out_);
  } else if (now - last_ > std::chrono::seconds(5) || done == total_) {
    fmt::print(out_, "{}: {}/{} ({:.0f}%), {:.0f}s elapsed, {:.0f}s left {}\n", label_, done, total_, 100 * fraction,
               elapsed, eta, detail);
    last_ = now;
  }
}

void ProgressBar::Finish(std::string_view summary) {
  finished_ = true;
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (tty_) fmt::print(out_, "\r\033[K");
  fmt::print(out_, "{}: done in {:.1f}s{}{}\n", label_, elapsed, summary.empty() ? "" : ", ", summary);
}

}  // namespace toile
