#include "toile/core/error.h"

#include <cerrno>
#include <cstring>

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

}  // namespace toile
