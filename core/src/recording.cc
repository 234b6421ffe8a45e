#include "toile/core/recording.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <random>
#include <string_view>

#include "toile/core/image_io.h"
#include "toile/core/log.h"

namespace toile {
namespace {

namespace fs = std::filesystem;

// Reads typed fields out of one journal document; errors name the journal line.
class DocReader {
 public:
  DocReader(const nlohmann::json& doc, std::string where) : doc_(doc), where_(std::move(where)) {}

  template <typename T>
  Status Get(std::string_view key, T& out, bool required = true) {
    auto it = doc_.find(std::string(key));
    if (it == doc_.end() || it->is_null()) {
      if (!required) return Ok();
      return MakeError(ErrorCode::kCorrupt, "{}: missing field '{}'", where_, key);
    }
    bool type_ok;
    if constexpr (std::same_as<T, std::string>)
      type_ok = it->is_string();
    else if constexpr (std::same_as<T, uint64_t>)
      type_ok = it->is_number_unsigned();
    else if constexpr (std::same_as<T, int>)
      type_ok = it->is_number_integer();
    else if constexpr (std::same_as<T, double>)
      type_ok = it->is_number();
    else
      type_ok = true;  // nlohmann::json
    if (!type_ok) {
      return MakeError(ErrorCode::kCorrupt, "{}: field '{}' has the wrong type ({})", where_, key,
                       it->type_name());
    }
    out = it->get<T>();
    return Ok();
  }
  Status GetObject(std::string_view key, nlohmann::json& out) {
    TOILE_RETURN_IF_ERROR(Get(key, out, /*required=*/false));
    if (out.is_null()) out = nlohmann::json::object();
    if (!out.is_object())
      return MakeError(ErrorCode::kCorrupt, "{}: field '{}' must be an object", where_, key);
    return Ok();
  }

 private:
  const nlohmann::json& doc_;
  std::string where_;
};

Result<StartDoc> ParseStart(const nlohmann::json& doc, const std::string& where) {
  DocReader r(doc, where);
  StartDoc s;
  TOILE_RETURN_IF_ERROR(r.Get("uid", s.uid));
  TOILE_RETURN_IF_ERROR(r.Get("time", s.time));
  TOILE_RETURN_IF_ERROR(r.Get("format_version", s.format_version));
  TOILE_RETURN_IF_ERROR(r.Get("plan", s.plan, false));
  TOILE_RETURN_IF_ERROR(r.GetObject("config", s.config));
  TOILE_RETURN_IF_ERROR(r.GetObject("calibration", s.calibration));
  TOILE_RETURN_IF_ERROR(r.GetObject("metadata", s.metadata));
  if (s.format_version < 1 || s.format_version > kRecordingFormatVersion) {
    return MakeError(ErrorCode::kUnsupported,
                     "{}: recording format version {} is not supported (this build reads 1 to {})",
                     where, s.format_version, kRecordingFormatVersion);
  }
  return s;
}

Result<DescriptorDoc> ParseDescriptor(const nlohmann::json& doc, const std::string& where) {
  DocReader r(doc, where);
  DescriptorDoc d;
  TOILE_RETURN_IF_ERROR(r.Get("uid", d.uid));
  TOILE_RETURN_IF_ERROR(r.Get("run_start", d.run_start));
  TOILE_RETURN_IF_ERROR(r.Get("name", d.name));
  TOILE_RETURN_IF_ERROR(r.Get("time", d.time));
  TOILE_RETURN_IF_ERROR(r.GetObject("data_keys", d.data_keys));
  TOILE_RETURN_IF_ERROR(r.GetObject("configuration", d.configuration));
  return d;
}

Result<EventDoc> ParseEvent(const nlohmann::json& doc, const std::string& where) {
  DocReader r(doc, where);
  EventDoc e;
  TOILE_RETURN_IF_ERROR(r.Get("seq_num", e.seq_num));
  TOILE_RETURN_IF_ERROR(r.Get("descriptor", e.descriptor));
  TOILE_RETURN_IF_ERROR(r.Get("stream", e.stream));
  TOILE_RETURN_IF_ERROR(r.Get("step_id", e.step_id));
  TOILE_RETURN_IF_ERROR(r.Get("time", e.time));
  TOILE_RETURN_IF_ERROR(r.GetObject("data", e.data));
  TOILE_RETURN_IF_ERROR(r.Get("frame", e.frame, false));
  return e;
}

Result<ResumeDoc> ParseResume(const nlohmann::json& doc, const std::string& where) {
  DocReader r(doc, where);
  ResumeDoc d;
  TOILE_RETURN_IF_ERROR(r.Get("time", d.time));
  TOILE_RETURN_IF_ERROR(r.Get("after_seq_num", d.after_seq_num));
  return d;
}

Result<StopDoc> ParseStop(const nlohmann::json& doc, const std::string& where) {
  DocReader r(doc, where);
  StopDoc s;
  std::string status;
  TOILE_RETURN_IF_ERROR(r.Get("run_start", s.run_start));
  TOILE_RETURN_IF_ERROR(r.Get("time", s.time));
  TOILE_RETURN_IF_ERROR(r.Get("exit_status", status));
  TOILE_RETURN_IF_ERROR(r.Get("reason", s.reason, false));
  TOILE_RETURN_IF_ERROR(r.Get("num_events", s.num_events));
  auto parsed = EnumFromString<ExitStatus>(status);
  if (!parsed)
    return MakeError(ErrorCode::kCorrupt, "{}: exit_status '{}' is not success, abort or fail",
                     where, status);
  s.exit_status = *parsed;
  return s;
}

// Frames may only live inside the session directory.
bool IsSafeRelativePath(std::string_view path) {
  if (path.empty() || path.front() == '/') return false;
  for (const auto& part : fs::path(path)) {
    if (part == "..") return false;
  }
  return true;
}

Status AddDocument(Recording& rec, std::string_view name, const nlohmann::json& doc,
                   const std::string& where) {
  const bool first = rec.start.uid.empty();
  if (first != (name == "start")) {
    return MakeError(ErrorCode::kCorrupt, "{}: {}", where,
                     first ? fmt::format("the first document must be 'start', found '{}'", name)
                           : std::string("a second 'start' document"));
  }
  if (rec.stop)
    return MakeError(ErrorCode::kCorrupt, "{}: '{}' document after 'stop'", where, name);
  if (name == "start") {
    TOILE_ASSIGN_OR_RETURN(rec.start, ParseStart(doc, where));
  } else if (name == "descriptor") {
    TOILE_ASSIGN_OR_RETURN(DescriptorDoc d, ParseDescriptor(doc, where));
    if (d.run_start != rec.start.uid) {
      return MakeError(ErrorCode::kCorrupt, "{}: descriptor belongs to run '{}', not '{}'", where,
                       d.run_start, rec.start.uid);
    }
    if (rec.FindStream(d.name))
      return MakeError(ErrorCode::kCorrupt, "{}: stream '{}' declared twice", where, d.name);
    rec.descriptors.push_back(std::move(d));
  } else if (name == "event") {
    TOILE_ASSIGN_OR_RETURN(EventDoc e, ParseEvent(doc, where));
    const DescriptorDoc* d = rec.FindStream(e.stream);
    if (!d || d->uid != e.descriptor) {
      return MakeError(ErrorCode::kCorrupt, "{}: event refers to an undeclared stream '{}'", where,
                       e.stream);
    }
    const uint64_t expected = rec.events.empty() ? 1 : rec.events.back().seq_num + 1;
    if (e.seq_num != expected) {
      return MakeError(ErrorCode::kCorrupt, "{}: seq_num {} where {} was expected", where,
                       e.seq_num, expected);
    }
    if (!e.frame.empty() && !IsSafeRelativePath(e.frame)) {
      return MakeError(ErrorCode::kCorrupt, "{}: frame path '{}' leaves the session directory",
                       where, e.frame);
    }
    rec.events.push_back(std::move(e));
  } else if (name == "resume") {
    TOILE_ASSIGN_OR_RETURN(ResumeDoc r, ParseResume(doc, where));
    rec.resumes.push_back(r);
  } else if (name == "stop") {
    TOILE_ASSIGN_OR_RETURN(StopDoc s, ParseStop(doc, where));
    if (s.num_events != rec.events.size()) {
      return MakeError(ErrorCode::kCorrupt, "{}: stop counts {} events, the journal holds {}",
                       where, s.num_events, rec.events.size());
    }
    rec.stop = std::move(s);
  } else {
    return MakeError(ErrorCode::kCorrupt, "{}: unknown document '{}'", where, name);
  }
  return Ok();
}

std::string FrameExtension(const AnyImage& frame, FrameFileFormat format) {
  if (std::holds_alternative<Image<float>>(frame)) return ".exr";
  return format == FrameFileFormat::kPng ? ".png" : ".tif";
}

}  // namespace

std::string NewUid() {
  static thread_local std::mt19937_64 rng(
      std::random_device{}() ^
      static_cast<uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count()));
  return fmt::format("{:016x}{:016x}", rng(), rng());
}

double UnixTimeNow() {
  using namespace std::chrono;
  return duration_cast<microseconds>(system_clock::now().time_since_epoch()).count() * 1e-6;
}

nlohmann::json ToJson(const StartDoc& d) {
  return {{"uid", d.uid},          {"time", d.time},     {"format_version", d.format_version},
          {"plan", d.plan},        {"config", d.config}, {"calibration", d.calibration},
          {"metadata", d.metadata}};
}
nlohmann::json ToJson(const DescriptorDoc& d) {
  return {{"uid", d.uid},   {"run_start", d.run_start}, {"name", d.name},
          {"time", d.time}, {"data_keys", d.data_keys}, {"configuration", d.configuration}};
}
nlohmann::json ToJson(const EventDoc& e) {
  nlohmann::json j = {{"seq_num", e.seq_num}, {"descriptor", e.descriptor},
                      {"stream", e.stream},   {"step_id", e.step_id},
                      {"time", e.time},       {"data", e.data}};
  if (!e.frame.empty()) j["frame"] = e.frame;
  return j;
}
nlohmann::json ToJson(const ResumeDoc& d) {
  return {{"time", d.time}, {"after_seq_num", d.after_seq_num}};
}
nlohmann::json ToJson(const StopDoc& d) {
  return {{"run_start", d.run_start},
          {"time", d.time},
          {"exit_status", EnumToString(d.exit_status)},
          {"reason", d.reason},
          {"num_events", d.num_events}};
}

const DescriptorDoc* Recording::FindStream(std::string_view name) const {
  for (const auto& d : descriptors) {
    if (d.name == name) return &d;
  }
  return nullptr;
}

Result<AnyImage> Recording::LoadFrame(const EventDoc& event) const {
  if (event.frame.empty()) {
    return MakeError(ErrorCode::kNotFound, "recording '{}': event {} (step '{}') has no frame",
                     directory.string(), event.seq_num, event.step_id);
  }
  auto image = ReadImage(FramePath(event));
  if (!image) {
    return std::unexpected(image.error().WithContext(fmt::format(
        "recording '{}', event {} (step '{}')", directory.string(), event.seq_num, event.step_id)));
  }
  return image;
}

std::set<std::string> Recording::CompletedSteps() const {
  std::set<std::string> steps;
  for (const auto& e : events) steps.insert(e.step_id);
  return steps;
}

Result<Recording> ReadRecording(const fs::path& directory) {
  const fs::path journal = directory / kJournalFileName;
  std::error_code ec;
  if (!fs::is_directory(directory, ec)) {
    return MakeError(ErrorCode::kNotFound, "recording '{}' is not a directory", directory.string());
  }
  auto text = ReadFileText(journal);
  if (!text)
    return std::unexpected(
        text.error().WithContext(fmt::format("recording '{}'", directory.string())));

  Recording rec;
  rec.directory = directory;
  size_t offset = 0;
  int line_number = 0;
  while (offset < text->size()) {
    ++line_number;
    const size_t newline = text->find('\n', offset);
    const bool complete = newline != std::string::npos;
    const size_t end = complete ? newline : text->size();
    std::string_view line(text->data() + offset, end - offset);
    const std::string where = fmt::format("{}:{}", journal.string(), line_number);
    const bool last = !complete || end + 1 >= text->size();
    const bool all_nul = !line.empty() && line.find_first_not_of('\0') == std::string_view::npos;

    auto fail_or_truncate = [&](const std::string& problem) -> Status {
      // A cut-off final line is what a crash mid-write leaves: drop it and say so.
      if (last && (!complete || all_nul)) {
        rec.truncated_tail =
            fmt::format("{}: last line is incomplete ({} bytes) and was dropped: {}", where,
                        line.size(), problem);
        Logger("core")->warn("{}", *rec.truncated_tail);
        return Ok();
      }
      return MakeError(ErrorCode::kCorrupt, "{}: {}", where, problem);
    };

    if (line.empty()) {
      if (!complete) break;
      TOILE_RETURN_IF_ERROR(fail_or_truncate("empty line"));
      offset = end + 1;
      continue;
    }
    nlohmann::json parsed = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (parsed.is_discarded() || !parsed.is_object() || !parsed.contains("name") ||
        !parsed["name"].is_string() || !parsed.contains("doc") || !parsed["doc"].is_object()) {
      TOILE_RETURN_IF_ERROR(fail_or_truncate(
          parsed.is_discarded() ? "malformed JSON" : "not a {\"name\", \"doc\"} document"));
      if (rec.truncated_tail) break;
    } else {
      TOILE_RETURN_IF_ERROR(
          AddDocument(rec, parsed["name"].get<std::string>(), parsed["doc"], where));
      rec.complete_bytes = complete ? end + 1 : end;
    }
    offset = complete ? end + 1 : end;
  }
  if (rec.start.uid.empty()) {
    return MakeError(ErrorCode::kCorrupt, "recording '{}': the journal holds no start document",
                     directory.string());
  }
  return rec;
}

namespace {

// What a start cut off before its first line (a crash, a kill) leaves: an empty frames/, a
// journal without one whole line (`journal` says whether there is one) and the cut-off journals
// of earlier such starts. Nothing was recorded there.
bool NothingRecorded(const fs::path& directory, bool& journal) {
  std::error_code ec;
  journal = false;
  for (const auto& entry : fs::directory_iterator(directory, ec)) {
    const std::string name = entry.path().filename().string();
    if (name == kFramesDirName && entry.is_directory(ec) && fs::is_empty(entry.path(), ec))
      continue;
    if (name.starts_with(std::string(kJournalFileName) + ".tail-")) continue;
    if (name != kJournalFileName) return false;
    std::ifstream in(entry.path(), std::ios::binary);
    if (std::find(std::istreambuf_iterator<char>(in), {}, '\n') != std::istreambuf_iterator<char>())
      return false;
    journal = true;
  }
  return !ec;
}

}  // namespace

RecordingWriter::RecordingWriter(Recording recording, AppendFile journal)
    : recording_(std::move(recording)),
      event_count_(recording_.events.size()),
      last_seq_(recording_.events.empty() ? 0 : recording_.events.back().seq_num),
      completed_steps_(recording_.CompletedSteps()),
      journal_(std::move(journal)) {
  recording_.events = {};
}

Result<RecordingWriter> RecordingWriter::Create(const fs::path& directory, StartDoc start) {
  std::error_code ec;
  bool cut_journal = false;
  if (fs::exists(directory, ec) && !fs::is_empty(directory, ec)) {
    if (!NothingRecorded(directory, cut_journal)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "cannot start a recording in '{}': the directory is not empty",
                       directory.string());
    }
  }
  if (cut_journal) {  // started again, the cut-off bytes kept aside as Resume keeps a cut-off tail
    const fs::path journal = directory / kJournalFileName;
    fs::path aside = journal;
    aside += fmt::format(".tail-start-{}", NewUid().substr(0, 8));
    if (std::rename(journal.c_str(), aside.c_str()) != 0)
      return std::unexpected(ErrnoError("move aside", journal.string(), errno));
    Logger("core")->warn(
        "'{}': an earlier start recorded nothing (its journal kept as '{}'): started again",
        directory.string(), aside.filename().string());
  }
  fs::create_directories(directory / kFramesDirName, ec);
  if (ec)
    return MakeError(ErrorCode::kIo, "cannot create recording directory '{}': {}",
                     directory.string(), ec.message());
  if (start.uid.empty()) start.uid = NewUid();
  if (start.time == 0) start.time = UnixTimeNow();
  start.format_version = kRecordingFormatVersion;
  TOILE_ASSIGN_OR_RETURN(AppendFile journal, AppendFile::Open(directory / kJournalFileName));
  Recording rec;
  rec.directory = directory;
  rec.start = start;
  RecordingWriter writer(std::move(rec), std::move(journal));
  TOILE_RETURN_IF_ERROR(writer.AppendLine("start", ToJson(start)));
  TOILE_RETURN_IF_ERROR(FsyncDirectory(directory));
  // The session's own entry in the storage root, so that a crash cannot lose the directory.
  TOILE_RETURN_IF_ERROR(FsyncDirectory(fs::absolute(directory).parent_path()));
  return writer;
}

Result<RecordingWriter> RecordingWriter::Resume(const fs::path& directory) {
  if (bool journal = false;
      fs::exists(directory / kJournalFileName) && NothingRecorded(directory, journal)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "recording '{}' was interrupted before its first line: nothing was recorded "
                     "to resume; start it again (without --resume) in the same directory",
                     directory.string());
  }
  TOILE_ASSIGN_OR_RETURN(Recording rec, ReadRecording(directory));
  if (rec.stop) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "recording '{}' ended with '{}'; only an interrupted session can be resumed",
                     directory.string(), EnumToString(rec.stop->exit_status));
  }
  const fs::path journal_path = directory / kJournalFileName;
  std::error_code ec;
  const uint64_t size = fs::file_size(journal_path, ec);
  if (ec) return MakeError(ErrorCode::kIo, "stat '{}': {}", journal_path.string(), ec.message());
  if (size > rec.complete_bytes) {
    // Keep the cut-off bytes for inspection, then cut the journal back to its last complete line.
    TOILE_ASSIGN_OR_RETURN(auto bytes, ReadFileBytes(journal_path));
    fs::path aside = journal_path;
    aside += fmt::format(".tail-{}", rec.complete_bytes);
    TOILE_RETURN_IF_ERROR(
        WriteFileAtomic(aside, std::span<const uint8_t>(bytes.data() + rec.complete_bytes,
                                                        bytes.size() - rec.complete_bytes)));
    if (::truncate(journal_path.c_str(), static_cast<off_t>(rec.complete_bytes)) != 0) {
      return std::unexpected(ErrnoError("truncate", journal_path.string(), errno));
    }
  }
  TOILE_ASSIGN_OR_RETURN(AppendFile journal, AppendFile::Open(journal_path));
  // A last document that parsed but lost its newline gets one before anything is appended.
  const bool needs_newline = rec.complete_bytes > 0 && [&] {
    std::ifstream in(journal_path, std::ios::binary);
    in.seekg(static_cast<std::streamoff>(rec.complete_bytes) - 1);
    return in.get() != '\n';
  }();
  RecordingWriter writer(std::move(rec), std::move(journal));
  if (needs_newline) TOILE_RETURN_IF_ERROR(writer.journal_.Append("\n"));
  writer.recording_.truncated_tail.reset();
  ResumeDoc resume{UnixTimeNow(), writer.last_seq_};
  TOILE_RETURN_IF_ERROR(writer.AppendLine("resume", ToJson(resume)));
  writer.recording_.resumes.push_back(resume);
  Logger("core")->info("resuming recording '{}' after event {}", directory.string(),
                       resume.after_seq_num);
  return writer;
}

Status RecordingWriter::AppendLine(std::string_view name, const nlohmann::json& doc) {
  nlohmann::json line = {{"name", name}, {"doc", doc}};
  std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  text.push_back('\n');
  return journal_.AppendDurably(text);
}

Result<DescriptorDoc> RecordingWriter::AddStream(std::string_view name, nlohmann::json data_keys,
                                                 nlohmann::json configuration) {
  if (const DescriptorDoc* existing = recording_.FindStream(name)) return *existing;
  if (name.empty()) return MakeError(ErrorCode::kInvalidArgument, "a stream needs a name");
  DescriptorDoc d{NewUid(),      recording_.start.uid, std::string(name),
                  UnixTimeNow(), std::move(data_keys), std::move(configuration)};
  TOILE_RETURN_IF_ERROR(AppendLine("descriptor", ToJson(d)));
  recording_.descriptors.push_back(d);
  return d;
}

Result<const DescriptorDoc*> RecordingWriter::StreamOrError(std::string_view stream) const {
  if (recording_.stop) {
    return MakeError(ErrorCode::kInvalidArgument, "recording '{}' is stopped",
                     recording_.directory.string());
  }
  const DescriptorDoc* d = recording_.FindStream(stream);
  if (!d) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "recording '{}': stream '{}' was not declared with AddStream",
                     recording_.directory.string(), stream);
  }
  return d;
}

Result<EventDoc> RecordingWriter::AppendEvent(EventDoc event) {
  if (auto status = AppendLine("event", ToJson(event)); !status) {
    return std::unexpected(status.error().WithContext(
        fmt::format("recording '{}': event {} (step '{}')", recording_.directory.string(),
                    event.seq_num, event.step_id)));
  }
  ++event_count_;
  last_seq_ = event.seq_num;
  completed_steps_.insert(event.step_id);
  return event;
}

Result<EventDoc> RecordingWriter::WriteEvent(std::string_view stream, std::string_view step_id,
                                             nlohmann::json data) {
  TOILE_ASSIGN_OR_RETURN(const DescriptorDoc* d, StreamOrError(stream));
  const uint64_t seq = last_seq_ + 1;
  return AppendEvent(
      EventDoc{seq, d->uid, d->name, std::string(step_id), UnixTimeNow(), std::move(data), {}});
}

Result<EventDoc> RecordingWriter::WriteFrame(std::string_view stream, std::string_view step_id,
                                             const AnyImage& frame, nlohmann::json data) {
  TOILE_ASSIGN_OR_RETURN(const DescriptorDoc* d, StreamOrError(stream));
  const uint64_t seq = last_seq_ + 1;
  const std::string relative = fmt::format("{}/{:08d}_{}{}", kFramesDirName, seq, d->name,
                                           FrameExtension(frame, frame_format_));
  const fs::path path = recording_.directory / relative;
  if (auto written = WriteImage(path, frame, Durability::kFsync); !written) {
    return std::unexpected(written.error().WithContext(
        fmt::format("recording '{}': frame of step '{}'", recording_.directory.string(), step_id)));
  }
  auto event = AppendEvent(EventDoc{seq, d->uid, d->name, std::string(step_id), UnixTimeNow(),
                                    std::move(data), relative});
  if (!event) {
    std::error_code ec;
    fs::remove(path, ec);  // its event could not be written: leave no orphan frame
  }
  return event;
}

Status RecordingWriter::Stop(ExitStatus exit_status, std::string_view reason) {
  if (recording_.stop) {
    return MakeError(ErrorCode::kInvalidArgument, "recording '{}' is already stopped",
                     recording_.directory.string());
  }
  StopDoc s{recording_.start.uid, UnixTimeNow(), exit_status, std::string(reason), event_count_};
  TOILE_RETURN_IF_ERROR(AppendLine("stop", ToJson(s)));
  recording_.stop = s;
  return Ok();
}

Status CheckFramesMatchCamera(const Recording& recording, int width, int height,
                              std::string_view calibration_name) {
  for (const EventDoc& event : recording.events) {
    if (event.frame.empty()) continue;
    TOILE_ASSIGN_OR_RETURN(AnyImage image, recording.LoadFrame(event));
    if (WidthOf(image) == width && HeightOf(image) == height) return Ok();
    return MakeError(ErrorCode::kInvalidArgument,
                     "{}: its frames are {}x{} ('{}'), the camera of {} is {}x{}: a calibration "
                     "of another rig or resolution? (calibrate from a scan of this rig)",
                     recording.directory.string(), WidthOf(image), HeightOf(image), event.frame,
                     calibration_name, width, height);
  }
  return Ok();
}

}  // namespace toile
