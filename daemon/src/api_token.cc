// The API's bearer token: made once, kept in a file only toiled's user reads.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "api_parts.h"
#include "toile/core/files.h"
#include "toile/core/log.h"
#include "toile/daemon/api.h"

namespace toile::daemon {

namespace fs = std::filesystem;

Result<std::string> LoadOrCreateToken(const fs::path& file) {
  struct stat st {};
  if (lstat(file.c_str(), &st) == 0) {
    if (S_ISLNK(st.st_mode))
      return MakeError(ErrorCode::kPermission,
                       "the API token file '{}' is a symbolic link: give the file itself",
                       file.string());
    if (!S_ISREG(st.st_mode))
      return MakeError(ErrorCode::kPermission, "the API token file '{}' is not a regular file",
                       file.string());
    if (st.st_uid != geteuid())
      return MakeError(ErrorCode::kPermission,
                       "the API token file '{}' belongs to user {}, not to toiled's user {}",
                       file.string(), st.st_uid, geteuid());
    if (st.st_mode & (S_IRWXG | S_IRWXO)) {
      return MakeError(ErrorCode::kPermission,
                       "the API token file '{}' can be read by others (mode {:o}): chmod 600 it",
                       file.string(), st.st_mode & 0777);
    }
    TOILE_ASSIGN_OR_RETURN(std::string token, ReadFileText(file));
    while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back())))
      token.pop_back();
    if (token.size() < 32)
      return MakeError(ErrorCode::kCorrupt,
                       "the API token file '{}' holds no token: remove it to "
                       "have a new one made",
                       file.string());
    return token;
  }
  uint8_t random[32];
  const int urandom = open("/dev/urandom", O_RDONLY | O_CLOEXEC);
  const bool read_all = urandom >= 0 && read(urandom, random, sizeof random) == sizeof random;
  if (urandom >= 0) close(urandom);
  if (!read_all) return MakeError(ErrorCode::kIo, "cannot read /dev/urandom for the API token");
  std::string token;
  for (uint8_t b : random) token += fmt::format("{:02x}", b);
  std::error_code ec;
  fs::create_directories(file.parent_path(), ec);
  const int fd = open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
  if (fd < 0)
    return MakeError(ErrorCode::kIo, "cannot create the API token file '{}': {}", file.string(),
                     std::strerror(errno));
  const std::string line = token + "\n";
  const bool written =
      write(fd, line.data(), line.size()) == ssize_t(line.size()) && fsync(fd) == 0;
  close(fd);
  if (!written)
    return MakeError(ErrorCode::kIo, "cannot write the API token file '{}'", file.string());
  Logger("daemon.api")->info("made the API token in {}", file.string());
  return token;
}

namespace api {

bool SameSecret(std::string_view a, std::string_view b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (size_t i = 0; i < a.size(); ++i) diff |= a[i] ^ (i < b.size() ? b[i] : 0);
  return diff == 0;
}

}  // namespace api
}  // namespace toile::daemon
