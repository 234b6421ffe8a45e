// Checks a command makes before its work (where it writes is there, writable and not full), and
// its failure once a progress bar is under way.
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "commands.h"
#include "toile/core/files.h"

namespace toile::cli {

int Fail(ProgressBar& bar, const std::string& message) {
  bar.Stop("failed");
  return Fail(message);
}

std::function<void(int, int)> ProgressTo(ProgressBar& bar) {
  return [&bar](int done, int total) {
    bar.SetTotal(total);
    bar.Update(done);
  };
}

Status PrepareOutputDir(const std::filesystem::path& dir, std::string_view flag,
                        uint64_t min_free_mb) {
  const std::filesystem::path where = dir.empty() ? std::filesystem::path(".") : dir;
  if (auto made = CreateDirectories(where); !made)
    return std::unexpected(made.error().WithContext(fmt::format("{} '{}'", flag, dir.string())));
  const std::string probe = (where / fmt::format(".toile-write-test-{}", ::getpid())).string();
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) {
    return MakeError(ErrorCode::kIo, "{} '{}': cannot write there: {}", flag, where.string(),
                     std::strerror(errno));
  }
  ::close(fd);
  ::unlink(probe.c_str());
  TOILE_ASSIGN_OR_RETURN(uint64_t free, FreeBytes(where));
  if (free < min_free_mb << 20) {
    return MakeError(ErrorCode::kDiskFull, "{} '{}': {} MiB free, {} MiB needed at least", flag,
                     where.string(), free >> 20, min_free_mb);
  }
  return Ok();
}

Status PrepareOutputFile(const std::filesystem::path& file, std::string_view flag,
                         uint64_t min_free_mb) {
  return PrepareOutputDir(file.parent_path(), flag, min_free_mb);
}

}  // namespace toile::cli
