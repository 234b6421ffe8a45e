// The recording format (docs/recording.md). A session is a directory holding journal.jsonl,
// one JSON document a line as {"name": ..., "doc": {...}}:
//   start       once, first: uid, time, format_version, plan, config and calibration snapshots
//   descriptor  one per stream: its name, data keys and configuration
//   event       one per captured frame (or reading): seq_num, step_id, stream, time, data
//               (device state: pattern, exposure, arm position...), frame file name
//   resume      each time an interrupted session is continued
//   stop        once, last: exit_status success|abort|fail, reason, num_events
// and frames/ beside it. A frame is written and fsynced before its event line, and the journal
// is fsynced after each line, so after a crash every event names a frame that exists.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "toile/core/config.h"
#include "toile/core/error.h"
#include "toile/core/files.h"
#include "toile/core/image.h"

namespace toile {

inline constexpr int kRecordingFormatVersion = 1;
inline constexpr std::string_view kJournalFileName = "journal.jsonl";
inline constexpr std::string_view kFramesDirName = "frames";

enum class ExitStatus { kSuccess, kAbort, kFail };
template <>
struct EnumNames<ExitStatus> {
  static constexpr std::pair<ExitStatus, std::string_view> kValues[] = {
      {ExitStatus::kSuccess, "success"},
      {ExitStatus::kAbort, "abort"},
      {ExitStatus::kFail, "fail"}};
};

struct StartDoc {
  std::string uid;  // filled by the writer when empty
  double time = 0;  // Unix seconds; filled by the writer when 0
  int format_version = kRecordingFormatVersion;
  std::string plan;                                       // the plan's name, e.g. "geometry"
  nlohmann::json config = nlohmann::json::object();       // the rig configuration snapshot
  nlohmann::json calibration = nlohmann::json::object();  // the calibration snapshot
  nlohmann::json metadata = nlohmann::json::object();     // operator, painting, software version...
};

struct DescriptorDoc {
  std::string uid;
  std::string run_start;
  std::string name;  // the stream, e.g. "geometry" or "reflectance"
  double time = 0;
  nlohmann::json data_keys = nlohmann::json::object();      // key -> {dtype, shape, units, source}
  nlohmann::json configuration = nlohmann::json::object();  // device settings for the stream
};

struct EventDoc {
  uint64_t seq_num = 0;    // 1, 2, 3... over the whole session
  std::string descriptor;  // the descriptor's uid
  std::string stream;      // the descriptor's name, for readers
  std::string step_id;     // the plan step this event completes
  double time = 0;
  nlohmann::json data = nlohmann::json::object();
  std::string frame;  // the frame file, relative to the session directory; empty for readings
};

struct ResumeDoc {
  double time = 0;
  uint64_t after_seq_num = 0;
};

struct StopDoc {
  std::string run_start;
  double time = 0;
  ExitStatus exit_status = ExitStatus::kSuccess;
  std::string reason;
  uint64_t num_events = 0;
};

// A recording read back from disk.
struct Recording {
  std::filesystem::path directory;
  StartDoc start;
  std::vector<DescriptorDoc> descriptors;
  std::vector<EventDoc> events;
  std::vector<ResumeDoc> resumes;
  std::optional<StopDoc> stop;
  // Set when the journal's last line was cut short (a crash mid-write): what was dropped.
  std::optional<std::string> truncated_tail;
  uint64_t complete_bytes = 0;  // the journal's length up to its last complete line

  bool interrupted() const { return !stop.has_value(); }
  const DescriptorDoc* FindStream(std::string_view name) const;
  std::filesystem::path FramePath(const EventDoc& event) const { return directory / event.frame; }
  // The frame of an event; errors name the recording and the frame.
  Result<AnyImage> LoadFrame(const EventDoc& event) const;
  // Step ids of every event, for resuming a plan where it stopped.
  std::set<std::string> CompletedSteps() const;
};

// That the recording's frames are the size of `camera`, from its first frame: a calibration of
// another rig (or of the same camera at another resolution) refused before any work, naming both.
Status CheckFramesMatchCamera(const Recording& recording, int width, int height,
                              std::string_view calibration_name);

// Reads a session directory. A truncated last line is dropped and reported in
// `truncated_tail` (everything before it is kept); any other malformed line is an error
// naming the journal and the line number.
Result<Recording> ReadRecording(const std::filesystem::path& directory);

enum class FrameFileFormat { kPng, kTiff };  // for integer frames; float frames are always EXR

class RecordingWriter {
 public:
  // Starts a new session in `directory`, which must not exist or be empty.
  static Result<RecordingWriter> Create(const std::filesystem::path& directory, StartDoc start);
  // Continues an interrupted session after its last complete event (a cut-off last line is
  // moved aside to journal.jsonl.tail-<offset> first). Refuses a session that has a stop document.
  static Result<RecordingWriter> Resume(const std::filesystem::path& directory);

  RecordingWriter(RecordingWriter&&) noexcept = default;
  RecordingWriter& operator=(RecordingWriter&&) noexcept = default;

  // Declares a stream; returns the existing descriptor when a resumed session already has it.
  Result<DescriptorDoc> AddStream(std::string_view name,
                                  nlohmann::json data_keys = nlohmann::json::object(),
                                  nlohmann::json configuration = nlohmann::json::object());

  // Writes the frame file (fsynced), then its event line (fsynced). On a full disk nothing of
  // this event is left behind and the error says kDiskFull; earlier frames are untouched.
  Result<EventDoc> WriteFrame(std::string_view stream, std::string_view step_id,
                              const AnyImage& frame,
                              nlohmann::json data = nlohmann::json::object());
  // An event without a frame (a reading such as an arm position check).
  Result<EventDoc> WriteEvent(std::string_view stream, std::string_view step_id,
                              nlohmann::json data = nlohmann::json::object());

  Status Stop(ExitStatus exit_status, std::string_view reason = {});

  // The session's start, streams, resumes and stop. Its events are not kept, so that a writer's
  // memory does not grow with the scan: only their count, the last sequence number and the steps
  // they completed (ReadRecording has the events).
  const Recording& recording() const { return recording_; }
  size_t event_count() const { return event_count_; }
  const std::set<std::string>& completed_steps() const { return completed_steps_; }
  const std::filesystem::path& directory() const { return recording_.directory; }
  void set_frame_format(FrameFileFormat format) { frame_format_ = format; }

 private:
  RecordingWriter(Recording recording, AppendFile journal);
  Status AppendLine(std::string_view name, const nlohmann::json& doc);
  Result<EventDoc> AppendEvent(EventDoc event);
  Result<const DescriptorDoc*> StreamOrError(std::string_view stream) const;

  Recording recording_;  // without events
  size_t event_count_ = 0;
  uint64_t last_seq_ = 0;
  std::set<std::string> completed_steps_;
  AppendFile journal_;
  FrameFileFormat frame_format_ = FrameFileFormat::kPng;
};

// 32 random hex digits.
std::string NewUid();
// Unix time in seconds, microsecond resolution.
double UnixTimeNow();

nlohmann::json ToJson(const StartDoc& doc);
nlohmann::json ToJson(const DescriptorDoc& doc);
nlohmann::json ToJson(const EventDoc& doc);
nlohmann::json ToJson(const ResumeDoc& doc);
nlohmann::json ToJson(const StopDoc& doc);

}  // namespace toile
