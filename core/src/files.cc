#include "toile/core/files.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>

namespace toile {
namespace {

Status WriteAll(int fd, const char* data, size_t size, const std::filesystem::path& path) {
  while (size > 0) {
    ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return std::unexpected(ErrnoError("write", path.string(), errno));
    }
    data += n;
    size -= static_cast<size_t>(n);
  }
  return Ok();
}

}  // namespace

Result<std::vector<uint8_t>> ReadFileBytes(const std::filesystem::path& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::unexpected(ErrnoError("open", path.string(), errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    int e = errno;
    ::close(fd);
    return std::unexpected(ErrnoError("stat", path.string(), e));
  }
  if (S_ISDIR(st.st_mode)) {
    ::close(fd);
    return MakeError(ErrorCode::kInvalidArgument, "'{}' is a directory, not a file", path.string());
  }
  std::vector<uint8_t> bytes;
  bytes.reserve(static_cast<size_t>(st.st_size));
  uint8_t buffer[1 << 16];
  for (;;) {
    ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0) {
      if (errno == EINTR) continue;
      int e = errno;
      ::close(fd);
      return std::unexpected(ErrnoError("read", path.string(), e));
    }
    if (n == 0) break;
    bytes.insert(bytes.end(), buffer, buffer + n);
  }
  ::close(fd);
  return bytes;
}

Result<std::string> ReadFileText(const std::filesystem::path& path) {
  TOILE_ASSIGN_OR_RETURN(auto bytes, ReadFileBytes(path));
  return std::string(bytes.begin(), bytes.end());
}

Status CreateDirectories(const std::filesystem::path& directory) {
  std::error_code ec;
  std::filesystem::create_directories(directory, ec);
  if (ec) {
    return MakeError(ErrorCode::kIo, "cannot create '{}': {}", directory.string(), ec.message());
  }
  return Ok();
}

Status FsyncDirectory(const std::filesystem::path& directory) {
  int fd = ::open(directory.empty() ? "." : directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return std::unexpected(ErrnoError("open directory", directory.string(), errno));
  int rc = ::fsync(fd);
  int e = errno;
  ::close(fd);
  if (rc != 0) return std::unexpected(ErrnoError("fsync directory", directory.string(), e));
  return Ok();
}

Status WriteFileAtomic(const std::filesystem::path& path, std::span<const uint8_t> bytes,
                       Durability durability) {
  std::filesystem::path tmp = path;
  tmp += ".tmp";
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return std::unexpected(ErrnoError("create", tmp.string(), errno));
  auto fail = [&](Error error) -> Status {
    ::close(fd);
    ::unlink(tmp.c_str());
    return std::unexpected(std::move(error));
  };
  if (auto written = WriteAll(fd, reinterpret_cast<const char*>(bytes.data()), bytes.size(), path);
      !written) {
    return fail(written.error());
  }
  if (durability == Durability::kFsync && ::fsync(fd) != 0) {
    return fail(ErrnoError("fsync", path.string(), errno));
  }
  if (::close(fd) != 0) {
    int e = errno;
    ::unlink(tmp.c_str());
    return std::unexpected(ErrnoError("close", path.string(), e));
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    int e = errno;
    ::unlink(tmp.c_str());
    return std::unexpected(ErrnoError("rename into place", path.string(), e));
  }
  if (durability == Durability::kFsync) return FsyncDirectory(path.parent_path());
  return Ok();
}

Status WriteFileAtomic(const std::filesystem::path& path, std::string_view text,
                       Durability durability) {
  return WriteFileAtomic(
      path, std::span(reinterpret_cast<const uint8_t*>(text.data()), text.size()), durability);
}

Result<AppendFile> AppendFile::Open(const std::filesystem::path& path) {
  int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) return std::unexpected(ErrnoError("open for append", path.string(), errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    int e = errno;
    ::close(fd);
    return std::unexpected(ErrnoError("stat", path.string(), e));
  }
  return AppendFile(fd, path, static_cast<uint64_t>(st.st_size));
}

AppendFile::AppendFile(AppendFile&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), path_(std::move(other.path_)), size_(other.size_) {}

AppendFile& AppendFile::operator=(AppendFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    path_ = std::move(other.path_);
    size_ = other.size_;
  }
  return *this;
}

AppendFile::~AppendFile() {
  if (fd_ >= 0) ::close(fd_);
}

Status AppendFile::Append(std::string_view data) {
  if (auto written = WriteAll(fd_, data.data(), data.size(), path_); !written) {
    // Cut a partial record off so the file still ends on a record boundary.
    if (::ftruncate(fd_, static_cast<off_t>(size_)) != 0) {
      return std::unexpected(written.error().WithContext(
          fmt::format("and cutting '{}' back to {} bytes failed too", path_.string(), size_)));
    }
    return written;
  }
  size_ += data.size();
  return Ok();
}

Status AppendFile::AppendDurably(std::string_view data) {
  const uint64_t before = size_;
  TOILE_RETURN_IF_ERROR(Append(data));
  if (Status synced = Sync(); !synced) {
    if (::ftruncate(fd_, static_cast<off_t>(before)) != 0)
      return std::unexpected(synced.error().WithContext(
          fmt::format("and cutting '{}' back to {} bytes failed too", path_.string(), before)));
    size_ = before;
    (void)::fdatasync(fd_);  // best effort: the cut itself made durable
    return synced;
  }
  return Ok();
}

Status AppendFile::Sync() {
  if (::fdatasync(fd_) != 0) return std::unexpected(ErrnoError("fdatasync", path_.string(), errno));
  return Ok();
}

Result<uint64_t> FreeBytes(const std::filesystem::path& path) {
  struct statvfs st {};
  if (::statvfs(path.c_str(), &st) != 0)
    return std::unexpected(ErrnoError("statvfs", path.string(), errno));
  return static_cast<uint64_t>(st.f_bavail) * st.f_frsize;
}

}  // namespace toile
