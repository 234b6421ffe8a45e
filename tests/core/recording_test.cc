#include "toile/core/recording.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "test_dir.h"
#include "toile/core/files.h"

namespace toile {
namespace {

using ::testing::HasSubstr;
using toile::testing::TempDir;
namespace fs = std::filesystem;

Image<uint16_t> Frame(int seed) {
  Image<uint16_t> image(24, 16, 1);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 24; ++x) image(x, y) = static_cast<uint16_t>(seed * 1000 + x * 31 + y);
  return image;
}

// A session of three geometry frames and one float frame, stopped with success.
void WriteSession(const fs::path& dir, bool stop = true) {
  StartDoc start;
  start.plan = "geometry";
  start.config = {{"camera", {{"driver", "sim"}}}};
  auto writer = RecordingWriter::Create(dir, start);
  ASSERT_TRUE(writer) << writer.error().message();
  ASSERT_TRUE(
      writer->AddStream("geometry", {{"frame", {{"dtype", "u16"}, {"shape", {16, 24, 1}}}}}));
  for (int i = 0; i < 3; ++i) {
    auto event = writer->WriteFrame("geometry", fmt::format("pattern-{}", i), AnyImage(Frame(i)),
                                    {{"pattern_index", i}, {"exposure_us", 8000}});
    ASSERT_TRUE(event) << event.error().message();
    EXPECT_EQ(event->seq_num, static_cast<uint64_t>(i + 1));
  }
  ASSERT_TRUE(writer->AddStream("maps"));
  ASSERT_TRUE(writer->WriteFrame("maps", "map", AnyImage(Image<float>(8, 8, 3, 1.25f))));
  if (stop) {
    ASSERT_TRUE(writer->Stop(ExitStatus::kSuccess));
  }
}

std::vector<std::string> Lines(const fs::path& journal) {
  std::ifstream in(journal);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

void WriteLines(const fs::path& journal, const std::vector<std::string>& lines,
                std::string_view tail = {}) {
  std::string text;
  for (const auto& l : lines) text += l + "\n";
  text += tail;
  ASSERT_TRUE(WriteFileAtomic(journal, text));
}

TEST(Recording, RoundTrips) {
  TempDir dir;
  WriteSession(dir / "s");
  auto rec = ReadRecording(dir / "s");
  ASSERT_TRUE(rec) << rec.error().message();
  EXPECT_EQ(rec->start.plan, "geometry");
  EXPECT_EQ(rec->start.config["camera"]["driver"], "sim");
  EXPECT_EQ(rec->start.uid.size(), 32u);
  ASSERT_EQ(rec->descriptors.size(), 2u);
  ASSERT_EQ(rec->events.size(), 4u);
  EXPECT_FALSE(rec->interrupted());
  EXPECT_EQ(rec->stop->exit_status, ExitStatus::kSuccess);
  EXPECT_EQ(rec->stop->num_events, 4u);
  EXPECT_FALSE(rec->truncated_tail);
  for (int i = 0; i < 3; ++i) {
    const EventDoc& e = rec->events[i];
    EXPECT_EQ(e.step_id, fmt::format("pattern-{}", i));
    EXPECT_EQ(e.data["pattern_index"], i);
    auto frame = rec->LoadFrame(e);
    ASSERT_TRUE(frame) << frame.error().message();
    const auto& image = std::get<Image<uint16_t>>(*frame);
    auto expected = Frame(i);
    EXPECT_TRUE(
        std::equal(image.values().begin(), image.values().end(), expected.values().begin()));
  }
  auto map = rec->LoadFrame(rec->events[3]);
  ASSERT_TRUE(map);
  EXPECT_EQ(std::get<Image<float>>(*map)(3, 3, 1), 1.25f);
  EXPECT_EQ(rec->CompletedSteps().size(), 4u);
}

TEST(Recording, TruncatedLastLineIsRecoveredWithEverythingBeforeIt) {
  TempDir dir;
  WriteSession(dir / "s", /*stop=*/false);
  const fs::path journal = dir / "s" / "journal.jsonl";
  auto lines = Lines(journal);
  // A crash in the middle of writing a fourth frame's event line.
  WriteLines(journal, lines, R"({"name":"event","doc":{"seq_num":5,"descriptor":"ab)");
  auto rec = ReadRecording(dir / "s");
  ASSERT_TRUE(rec) << rec.error().message();
  ASSERT_TRUE(rec->truncated_tail.has_value());
  EXPECT_THAT(*rec->truncated_tail, HasSubstr(fmt::format("journal.jsonl:{}", lines.size() + 1)));
  EXPECT_EQ(rec->events.size(), 4u);
  EXPECT_TRUE(rec->interrupted());
  for (const auto& e : rec->events) EXPECT_TRUE(rec->LoadFrame(e)) << e.frame;
}

TEST(Recording, AStartCutOffBeforeItsFirstLineIsStartedAgainNotResumed) {
  TempDir dir;
  const fs::path session = dir / "s";
  fs::create_directories(session / "frames");
  std::ofstream(session / "journal.jsonl") << R"({"name":"start","doc":{"uid":"ab)";  // no newline
  auto resumed = RecordingWriter::Resume(session);
  ASSERT_FALSE(resumed);
  EXPECT_THAT(resumed.error().message(), HasSubstr("interrupted before its first line"));
  EXPECT_THAT(resumed.error().message(), HasSubstr("start it again (without --resume)"));
  StartDoc start;
  start.plan = "geometry";
  auto again = RecordingWriter::Create(session, start);
  ASSERT_TRUE(again) << again.error().message();
  ASSERT_TRUE(again->Stop(ExitStatus::kSuccess));
  auto rec = ReadRecording(session);
  ASSERT_TRUE(rec) << rec.error().message();
  EXPECT_EQ(rec->start.plan, "geometry");
  size_t kept = 0;
  for (const auto& entry : fs::directory_iterator(session))
    kept += entry.path().filename().string().starts_with("journal.jsonl.tail-start-");
  EXPECT_EQ(kept, 1u) << "the cut-off bytes kept aside";
  // A directory that holds a whole line is not reused.
  auto refused = RecordingWriter::Create(session, start);
  ASSERT_FALSE(refused);
  EXPECT_THAT(refused.error().message(), HasSubstr("not empty"));
}

TEST(Recording, CorruptedMiddleLineIsRefusedWithItsLineNumber) {
  TempDir dir;
  WriteSession(dir / "s");
  const fs::path journal = dir / "s" / "journal.jsonl";
  auto lines = Lines(journal);
  lines[3] = lines[3].substr(0, lines[3].size() / 2);  // a torn line with more after it
  WriteLines(journal, lines);
  auto rec = ReadRecording(dir / "s");
  ASSERT_FALSE(rec);
  EXPECT_EQ(rec.error().code(), ErrorCode::kCorrupt);
  EXPECT_THAT(rec.error().message(), HasSubstr("journal.jsonl:4: malformed JSON"));
}

TEST(Recording, StructuralErrorsNameTheLine) {
  TempDir dir;
  WriteSession(dir / "s");
  const fs::path journal = dir / "s" / "journal.jsonl";
  auto lines = Lines(journal);
  {
    auto bad = lines;
    std::swap(bad[3], bad[4]);  // seq_num out of order
    WriteLines(journal, bad);
    auto rec = ReadRecording(dir / "s");
    ASSERT_FALSE(rec);
    EXPECT_THAT(rec.error().message(),
                HasSubstr("journal.jsonl:4: seq_num 3 where 2 was expected"));
  }
  {
    auto bad = lines;
    bad.erase(bad.begin());  // no start document
    WriteLines(journal, bad);
    auto rec = ReadRecording(dir / "s");
    ASSERT_FALSE(rec);
    EXPECT_THAT(rec.error().message(),
                HasSubstr("journal.jsonl:1: the first document must be 'start'"));
  }
  {
    auto bad = lines;
    auto doc = nlohmann::json::parse(bad[2]);
    doc["doc"]["frame"] = "../../etc/passwd";
    bad[2] = doc.dump();
    WriteLines(journal, bad);
    auto rec = ReadRecording(dir / "s");
    ASSERT_FALSE(rec);
    EXPECT_THAT(rec.error().message(), HasSubstr("leaves the session directory"));
  }
  {
    auto bad = lines;
    auto doc = nlohmann::json::parse(bad[2]);
    doc["doc"]["seq_num"] = "one";
    bad[2] = doc.dump();
    WriteLines(journal, bad);
    auto rec = ReadRecording(dir / "s");
    ASSERT_FALSE(rec);
    EXPECT_THAT(rec.error().message(),
                HasSubstr("journal.jsonl:3: field 'seq_num' has the wrong type"));
  }
}

TEST(Recording, MissingFrameNamesRecordingAndFrame) {
  TempDir dir;
  WriteSession(dir / "s");
  auto rec = ReadRecording(dir / "s");
  ASSERT_TRUE(rec);
  fs::remove(rec->FramePath(rec->events[1]));
  auto frame = rec->LoadFrame(rec->events[1]);
  ASSERT_FALSE(frame);
  EXPECT_THAT(frame.error().message(), HasSubstr("event 2 (step 'pattern-1')"));
  EXPECT_THAT(frame.error().message(), HasSubstr(rec->events[1].frame));
}

TEST(Recording, ResumeContinuesAfterTheLastCompleteEvent) {
  TempDir dir;
  WriteSession(dir / "s", /*stop=*/false);
  const fs::path journal = dir / "s" / "journal.jsonl";
  auto lines = Lines(journal);
  WriteLines(journal, lines, R"({"name":"event","doc":{"seq_)");
  auto writer = RecordingWriter::Resume(dir / "s");
  ASSERT_TRUE(writer) << writer.error().message();
  EXPECT_EQ(writer->event_count(), 4u);
  ASSERT_TRUE(writer->AddStream("geometry"));  // already declared: the same descriptor
  auto event = writer->WriteFrame("geometry", "pattern-3", AnyImage(Frame(3)));
  ASSERT_TRUE(event);
  EXPECT_EQ(event->seq_num, 5u);
  ASSERT_TRUE(writer->Stop(ExitStatus::kSuccess));

  auto rec = ReadRecording(dir / "s");
  ASSERT_TRUE(rec) << rec.error().message();
  EXPECT_FALSE(rec->truncated_tail);
  EXPECT_EQ(rec->events.size(), 5u);
  EXPECT_EQ(rec->descriptors.size(), 2u);
  ASSERT_EQ(rec->resumes.size(), 1u);
  EXPECT_EQ(rec->resumes[0].after_seq_num, 4u);
  // The cut-off bytes were kept aside, not thrown away.
  int tails = 0;
  for (const auto& entry : fs::directory_iterator(dir / "s")) {
    if (entry.path().filename().string().starts_with("journal.jsonl.tail-")) ++tails;
  }
  EXPECT_EQ(tails, 1);
  // A stopped session cannot be resumed.
  auto again = RecordingWriter::Resume(dir / "s");
  ASSERT_FALSE(again);
  EXPECT_THAT(again.error().message(), HasSubstr("only an interrupted session can be resumed"));
}

TEST(Recording, CreateRefusesANonEmptyDirectory) {
  TempDir dir;
  WriteSession(dir / "s");
  auto writer = RecordingWriter::Create(dir / "s", StartDoc{});
  ASSERT_FALSE(writer);
  EXPECT_THAT(writer.error().message(), HasSubstr("not empty"));
}

TEST(Recording, UndeclaredStreamIsAnError) {
  TempDir dir;
  auto writer = RecordingWriter::Create(dir / "s", StartDoc{});
  ASSERT_TRUE(writer);
  auto event = writer->WriteFrame("nope", "x", AnyImage(Frame(0)));
  ASSERT_FALSE(event);
  EXPECT_THAT(event.error().message(), HasSubstr("stream 'nope' was not declared"));
}

}  // namespace
}  // namespace toile

namespace toile {
namespace {

// A crash can cut exactly the newline of a complete document: the document is kept, and the
// resumed session goes on after it on a line of its own.
TEST(Recording, ResumeAfterACompleteLastLineWithoutItsNewline) {
  toile::testing::TempDir dir;
  WriteSession(dir / "s", /*stop=*/false);
  const std::filesystem::path journal = dir / "s" / "journal.jsonl";
  auto lines = Lines(journal);
  std::string text;
  for (size_t i = 0; i < lines.size(); ++i) text += lines[i] + (i + 1 < lines.size() ? "\n" : "");
  ASSERT_TRUE(WriteFileAtomic(journal, text));
  auto writer = RecordingWriter::Resume(dir / "s");
  ASSERT_TRUE(writer) << writer.error().message();
  EXPECT_EQ(writer->event_count(), 4u);
  ASSERT_TRUE(writer->WriteFrame("geometry", "pattern-3", AnyImage(Frame(3))));
  ASSERT_TRUE(writer->Stop(ExitStatus::kSuccess));
  auto rec = ReadRecording(dir / "s");
  ASSERT_TRUE(rec) << rec.error().message();
  EXPECT_EQ(rec->events.size(), 5u);
  EXPECT_FALSE(rec->truncated_tail);
}

}  // namespace
}  // namespace toile
