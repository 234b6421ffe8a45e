// The session journal, read and resumed: every complete line survives. Whatever the bytes, a
// journal that reads back is resumed with exactly its complete lines kept (the cut-off tail set
// aside), and what is resumed reads back as the same events.
#include "fuzz.h"
#include "toile/core/files.h"
#include "toile/core/recording.h"

namespace fs = std::filesystem;
using toile::fuzz::Require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const fs::path dir = toile::fuzz::Scratch() / "session";
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir / toile::kFramesDirName);
  toile::fuzz::WriteFile(dir / toile::kJournalFileName, data, size);
  auto read = toile::ReadRecording(dir);
  if (!read) return 0;
  Require(read->complete_bytes <= size, "complete_bytes within the journal");
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::string kept = text.substr(0, size_t(read->complete_bytes));
  if (!read->interrupted()) return 0;
  auto writer = toile::RecordingWriter::Resume(dir);
  Require(bool(writer), "an interrupted journal that reads can be resumed");
  auto after = toile::ReadFileText(dir / toile::kJournalFileName);
  Require(after && after->starts_with(kept), "every complete line survives the resume");
  auto again = toile::ReadRecording(dir);
  Require(again && again->events.size() == read->events.size(),
          "the resumed journal reads back with the same events");
  for (size_t i = 0; i < read->events.size(); ++i)
    Require(again->events[i].seq_num == read->events[i].seq_num &&
                again->events[i].step_id == read->events[i].step_id,
            "the resumed journal's events are the same");
  return 0;
}
