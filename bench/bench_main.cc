// main() for every benchmark binary. Benchmarks come in pairs named BM_<Case>_Baseline and
// BM_<Case>_Toile (same arguments); after the run, each pair's ratio is printed, measured in
// the same process, since absolute times drift on a shared machine.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <string>

namespace {

class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const auto& run : runs) {
      if (run.error_occurred || run.run_type != Run::RT_Iteration) continue;
      times_[run.benchmark_name()] = run.GetAdjustedRealTime();
    }
  }
  void PrintRatios() const {
    bool header = false;
    for (const auto& [name, toile_time] : times_) {
      const auto pos = name.find("_Toile");
      if (pos == std::string::npos) continue;
      std::string baseline = name;
      baseline.replace(pos, 6, "_Baseline");
      auto it = times_.find(baseline);
      if (it == times_.end()) continue;
      if (!header) {
        std::printf("\n%-60s %14s %14s %15s\n", "case (same run)", "baseline", "toile",
                    "baseline/toile");
        header = true;
      }
      std::printf("%-60s %14.4g %14.4g %14.2fx\n", name.substr(0, pos).c_str(), it->second,
                  toile_time, it->second / toile_time);
    }
  }

 private:
  std::map<std::string, double> times_;
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  reporter.PrintRatios();
  benchmark::Shutdown();
  return 0;
}
