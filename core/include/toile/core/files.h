// Durable file I/O: whole-file reads, crash-safe whole-file writes (temporary file, fsync,
// rename, fsync of the directory), and an append-only file for journals. Every error names
// the path and the operation, and a full disk is reported as ErrorCode::kDiskFull.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

#include "toile/core/error.h"

namespace toile {

Result<std::vector<uint8_t>> ReadFileBytes(const std::filesystem::path& path);
Result<std::string> ReadFileText(const std::filesystem::path& path);

enum class Durability { kNone, kFsync };

// Writes `bytes` to `path` through `path.tmp` and a rename, so `path` is never half written.
// With kFsync the file and its directory are flushed to stable storage before returning.
// On failure (a full disk included) the temporary file is removed and `path` is untouched.
Status WriteFileAtomic(const std::filesystem::path& path, std::span<const uint8_t> bytes,
                       Durability durability = Durability::kFsync);
Status WriteFileAtomic(const std::filesystem::path& path, std::string_view text,
                       Durability durability = Durability::kFsync);

Status FsyncDirectory(const std::filesystem::path& directory);
// create_directories; an error names the directory.
Status CreateDirectories(const std::filesystem::path& directory);

// A file opened for appending whole records; each Append is one write(2) loop, Sync is fdatasync.
class AppendFile {
 public:
  static Result<AppendFile> Open(const std::filesystem::path& path);
  AppendFile(AppendFile&& other) noexcept;
  AppendFile& operator=(AppendFile&& other) noexcept;
  AppendFile(const AppendFile&) = delete;
  AppendFile& operator=(const AppendFile&) = delete;
  ~AppendFile();

  // Appends all of `data`. If the write fails part way (e.g. a full disk) the file is cut
  // back to its previous length, so no partial record is left behind.
  Status Append(std::string_view data);
  Status Sync();
  // Append, then fdatasync: when either fails the file is cut back to its previous length, so
  // it never keeps a record that was not made durable (a journal line whose event the writer
  // reported as failed).
  Status AppendDurably(std::string_view data);
  uint64_t size() const { return size_; }
  const std::filesystem::path& path() const { return path_; }

 private:
  AppendFile(int fd, std::filesystem::path path, uint64_t size)
      : fd_(fd), path_(std::move(path)), size_(size) {}
  int fd_ = -1;
  std::filesystem::path path_;
  uint64_t size_ = 0;
};

// Bytes free for an unprivileged writer on the file system holding `path`.
Result<uint64_t> FreeBytes(const std::filesystem::path& path);

}  // namespace toile
