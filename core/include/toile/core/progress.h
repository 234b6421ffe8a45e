// Progress of long work on a terminal: a bar redrawn in place on stderr when it is a terminal,
// and a line every few seconds otherwise (logs, CI).
#pragma once

#include <chrono>
#include <cstdio>
#include <string>
#include <string_view>

namespace toile {

class ProgressBar {
 public:
  ProgressBar(std::string label, int total, std::FILE* out = stderr);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void Update(int done, std::string_view detail = {});
  // For work whose size is known only once it has started.
  void SetTotal(int total) { total_ = total > 0 ? total : 1; }
  void Finish(std::string_view summary = {});

 private:
  std::string label_;
  int total_;
  std::FILE* out_;
  bool tty_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace toile
