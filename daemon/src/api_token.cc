// The API's secrets: the bearer token, made once and kept in a file only toiled's user reads, and
// the session cookies a browser gets for it.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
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
  TOILE_ASSIGN_OR_RETURN(const std::string token, api::RandomSecret());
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

Result<std::string> RandomSecret() {
  uint8_t random[32];
  const int urandom = open("/dev/urandom", O_RDONLY | O_CLOEXEC);
  const bool read_all = urandom >= 0 && read(urandom, random, sizeof random) == sizeof random;
  if (urandom >= 0) close(urandom);
  if (!read_all) return MakeError(ErrorCode::kIo, "cannot read /dev/urandom for a secret");
  std::string secret;
  for (uint8_t b : random) secret += fmt::format("{:02x}", b);
  return secret;
}

Result<std::string> CookieSessions::Open() {
  TOILE_ASSIGN_OR_RETURN(std::string value, RandomSecret());
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard lock(mutex_);
  std::erase_if(opened_, [&](const auto& s) { return now - s.second > kLifetime; });
  while (opened_.size() >= kMax)
    opened_.erase(
        std::min_element(opened_.begin(), opened_.end(),
                         [](const auto& a, const auto& b) { return a.second < b.second; }));
  opened_.emplace(value, now);
  return value;
}

bool CookieSessions::Valid(std::string_view value) const {
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard lock(mutex_);
  bool valid = false;
  for (const auto& [open, since] : opened_)  // every one compared, in constant time each
    valid |= SameSecret(value, open) && now - since <= kLifetime;
  return valid;
}

void CookieSessions::Close(std::string_view value) {
  std::lock_guard lock(mutex_);
  if (auto it = opened_.find(value); it != opened_.end()) opened_.erase(it);
}

std::string CookieValue(std::string_view header, std::string_view name) {
  while (!header.empty()) {
    const size_t end = std::min(header.find(';'), header.size());
    std::string_view pair = header.substr(0, end);
    header.remove_prefix(std::min(end + 1, header.size()));
    while (!pair.empty() && pair.front() == ' ') pair.remove_prefix(1);
    const size_t eq = pair.find('=');
    if (eq != std::string_view::npos && pair.substr(0, eq) == name)
      return std::string(pair.substr(eq + 1));
  }
  return {};
}

bool SameSecret(std::string_view a, std::string_view b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (size_t i = 0; i < a.size(); ++i) diff |= a[i] ^ (i < b.size() ? b[i] : 0);
  return diff == 0;
}

}  // namespace api
}  // namespace toile::daemon
