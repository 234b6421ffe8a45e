// What every scan plan is made of: frames captured and written as recording steps, patterns
// shown, the arm moved and its reported position recorded. A plan is a sequence of these steps;
// a step already in the recording is skipped, so that an interrupted scan resumes where it
// stopped.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <set>
#include <stop_token>
#include <string>
#include <vector>

#include "toile/core/recording.h"
#include "toile/core/serial_worker.h"
#include "toile/drivers/camera.h"
#include "toile/drivers/light_arm.h"
#include "toile/drivers/projector.h"

namespace toile::acquisition {

// What every scan sets on the camera, and how long it waits for the devices.
struct CaptureSettingsOptions {
  double gain_db = 0;
  drivers::PixelFormat pixel_format = drivers::PixelFormat::kBayerRG12;
  double capture_timeout_ms = 20000;
  // A frame that does not come within capture_timeout_ms, or comes torn (packets lost), is
  // captured again this many times (the pattern or lamp unchanged, stale frames flushed).
  int capture_retries = 2;
  double move_timeout_ms = 30000;

  template <typename V>
  void Fields(V& v) {
    v("gain_db", gain_db);
    v("pixel_format", pixel_format);
    v("capture_timeout_ms", capture_timeout_ms);
    v("capture_retries", capture_retries);
    v("move_timeout_ms", move_timeout_ms);
  }
  Status Validate() const;
};

struct ScanProgress {
  int done = 0;
  int total = 0;
  std::string step_id;
};

struct ScanDevices {
  drivers::Camera& camera;
  drivers::Projector& projector;
  drivers::LightArm& arm;
};

// The devices whose identities a stream's configuration records.
enum class Identify { kCamera = 1, kProjector = 2, kArm = 4 };
constexpr int operator|(Identify a, Identify b) { return int(a) | int(b); }
constexpr int operator|(int a, Identify b) { return a | int(b); }

// The steps of one plan's run. Each frame is written on the scan's writer thread while the next
// is captured; at most one write is in flight, so the journal keeps capture order and an error
// stops the scan at the next frame.
class ScanSteps {
 public:
  // `total`: the frames of the whole plan (the progress).
  ScanSteps(ScanDevices devices, RecordingWriter& writer, const CaptureSettingsOptions& settings,
            int total, const std::function<void(const ScanProgress&)>& progress,
            std::stop_token stop);

  ScanDevices devices() const { return devices_; }
  std::stop_token stop() const { return stop_; }
  drivers::Milliseconds capture_timeout() const { return capture_timeout_; }
  drivers::Milliseconds move_timeout() const { return move_timeout_; }
  // Recorded before an interruption.
  bool done(const std::string& step) const { return completed_.contains(step); }

  // A stream of the plan: its frames as the camera delivers them in the plan's pixel format,
  // `configuration` with the identities of the devices `identify` names ("camera", "projector",
  // "arm") added.
  Status AddStream(std::string_view stream, nlohmann::json configuration, int identify);
  // One frame of what is shown now as step `step` of `stream`, with `data` and the settings the
  // camera applied. A lost or torn frame is captured again (capture_retries).
  Status Capture(std::string_view stream, const std::string& step, double exposure_us,
                 nlohmann::json data);
  // Every pattern of the prepared sequence at every exposure: steps "<prefix>/pNNN/eK", events
  // with pattern_index and exposure_index (and `data`). A pattern is shown once for its exposures.
  Status CapturePatterns(std::string_view stream, std::string_view prefix, int patterns,
                         const std::vector<double>& exposures_us, const nlohmann::json& data);
  // Every step CapturePatterns would take with these arguments recorded before an interruption.
  bool PatternsDone(std::string_view prefix, int patterns,
                    const std::vector<double>& exposures_us) const;
  // Moves the arm to `to` and records the position commanded (data["arm"]) and the one the arm
  // reports once there (data["arm_reported"]).
  Status MoveArm(const drivers::ArmPosition& to, nlohmann::json& data);
  // Records the position the arm reports (data["arm_reported"]), moving nothing.
  Status RecordArm(nlohmann::json& data);
  // Waits for the frame being written; the writer serves one caller at a time.
  Status Finish();
  // Frames captured again after a loss or a tear, over the scan.
  int retried() const { return retried_; }

 private:
  Status CaptureWhole(const std::string& step, drivers::Frame& out, int& attempt);

  ScanDevices devices_;
  RecordingWriter& writer_;
  CaptureSettingsOptions settings_;
  drivers::Milliseconds capture_timeout_, move_timeout_;
  std::set<std::string> completed_;
  const std::function<void(const ScanProgress&)>& progress_;
  std::stop_token stop_;
  ScanProgress state_;
  int retried_ = 0;
  // Last: whatever happens, the frame being written is finished (its destructor waits) before
  // the members its task uses go.
  SerialWorker frame_writer_;
};

// {"azimuth_deg": …, "elevation_deg": …}, and a list of them.
nlohmann::json PositionJson(const drivers::ArmPosition& position);
nlohmann::json PositionsJson(const std::vector<drivers::ArmPosition>& positions);

}  // namespace toile::acquisition
