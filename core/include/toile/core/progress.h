// Progress of long work on a terminal: a bar redrawn in place on stderr when it is a terminal,
// and a line every few seconds otherwise (logs, CI). Between updates a ticker keeps showing that
// the work goes on (a spinner on a terminal, a "still working" line every 10 s otherwise), so no
// phase is silent. "done" is printed by Finish only: work abandoned (an error, an exception)
// ends with "stopped".
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>

namespace toile {

class ProgressBar {
 public:
  // `still_working`: off a terminal, the longest silence between two lines.
  ProgressBar(std::string label, int total, std::FILE* out = stderr,
              std::chrono::milliseconds still_working = std::chrono::seconds(10));
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void Update(int done, std::string_view detail = {});
  // For work whose size is known only once it has started.
  void SetTotal(int total);
  // What the work does now, when it has no count of its own (e.g. "the final refinement").
  void SetDetail(std::string_view detail);
  // Success: "LABEL: done in Ns[, summary]".
  void Finish(std::string_view summary = {});
  // Failure or abandonment: "LABEL: stopped after Ns[: why]". The destructor calls it.
  void Stop(std::string_view why = {});

 private:
  void Tick(std::stop_token stop);
  void DrawLocked(bool tick);
  void End(std::string_view verb, std::string_view text);

  std::string label_;
  int total_;
  int done_ = 0;
  std::string detail_;
  std::FILE* out_;
  bool tty_;
  std::chrono::milliseconds still_working_;
  bool finished_ = false;
  int spin_ = 0;
  std::chrono::steady_clock::time_point start_, last_;
  std::mutex mutex_;
  std::condition_variable_any wake_;
  std::jthread ticker_;  // last: it starts once everything above is set
};

}  // namespace toile
