#include "toile/core/error.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>

namespace toile {

Error Error::WithContext(std::string_view context) const& {
  return Error(code_, fmt::format("{}: {}", context, message_), key_);
}

Error Error::WithContext(std::string_view context) && {
  message_ = fmt::format("{}: {}", context, message_);
  return std::move(*this);
}

std::string Error::ToString() const {
  return fmt::format("{}: {}", toile::ToString(code_), message_);
}

Error ErrnoError(std::string_view operation, std::string_view what, int errnum) {
  ErrorCode code = ErrorCode::kIo;
  switch (errnum) {
    case ENOSPC:
    case EDQUOT:
      code = ErrorCode::kDiskFull;
      break;
    case ENOENT:
      code = ErrorCode::kNotFound;
      break;
    case EACCES:
    case EPERM:
      code = ErrorCode::kPermission;
      break;
    case ENODEV:
    case ENXIO:
      code = ErrorCode::kDisconnected;
      break;
    case ETIMEDOUT:
      code = ErrorCode::kTimeout;
      break;
    case EBUSY:
      code = ErrorCode::kBusy;
      break;
    default:
      break;
  }
  return Error(code, fmt::format("{} '{}': {}", operation, what, std::strerror(errnum)));
}

int ReportEscapedException(std::string_view program) noexcept {
  const int n = int(program.size());
  try {
    throw;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%.*s: error: %s\n", n, program.data(), e.what());
  } catch (...) {
    std::fprintf(stderr, "%.*s: error: an unknown exception\n", n, program.data());
  }
  return 1;
}

}  // namespace toile
