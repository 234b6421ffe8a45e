// Errors for recoverable failures: every fallible operation returns Result<T> (std::expected).
#pragma once

#include <fmt/format.h>

#include <expected>
#include <string>
#include <string_view>
#include <utility>

#include "toile/core/enum_names.h"

namespace toile {

enum class ErrorCode {
  kInvalidArgument,  // a value that breaks a constraint (config value, option, argument)
  kParse,            // malformed text or file contents
  kNotFound,         // a file, key, device or resource that does not exist
  kIo,               // the operating system refused a read or write
  kDiskFull,         // ENOSPC / EDQUOT: nothing was lost, but nothing more can be written
  kCorrupt,          // a file that is not what it claims to be, or is truncated
  kDevice,           // a device reported a failure
  kDisconnected,     // a device went away; reopening may help
  kTimeout,          // a blocking call ran past its deadline
  kCancelled,        // a blocking call was cancelled through its stop token
  kBusy,             // the resource is in use; try again later
  kUnsupported,      // the operation or value is not supported by this device or build
  kPermission,       // permission denied (device node, file)
  kInternal,         // a bug: an invariant that should hold did not
};

}  // namespace toile

template <>
struct toile::EnumNames<toile::ErrorCode> {
  using C = toile::ErrorCode;
  static constexpr std::pair<C, std::string_view> kValues[] = {
      {C::kInvalidArgument, "invalid argument"},
      {C::kParse, "parse error"},
      {C::kNotFound, "not found"},
      {C::kIo, "I/O error"},
      {C::kDiskFull, "disk full"},
      {C::kCorrupt, "corrupt data"},
      {C::kDevice, "device error"},
      {C::kDisconnected, "device disconnected"},
      {C::kTimeout, "timeout"},
      {C::kCancelled, "cancelled"},
      {C::kBusy, "busy"},
      {C::kUnsupported, "unsupported"},
      {C::kPermission, "permission denied"},
      {C::kInternal, "internal error"}};
};

namespace toile {

inline std::string_view ToString(ErrorCode code) { return EnumToString(code); }

// An error carries a code, a message that names the offending thing (the config key and line,
// the file and field, the device and operation), and optionally the dotted key of the option
// it concerns so that a configuration loader can add the line it was read from.
class Error {
 public:
  Error(ErrorCode code, std::string message, std::string key = {})
      : code_(code), message_(std::move(message)), key_(std::move(key)) {}

  ErrorCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // Dotted option path ("camera.intrinsics.fx") when the error is about an option, else empty.
  const std::string& key() const { return key_; }

  // Returns the same error with "context: " put before the message.
  Error WithContext(std::string_view context) const&;
  Error WithContext(std::string_view context) &&;

  // "<code>: <message>", for logs and command-line output.
  std::string ToString() const;

 private:
  ErrorCode code_;
  std::string message_;
  std::string key_;
};

template <typename T>
using Result = std::expected<T, Error>;
using Status = std::expected<void, Error>;

inline Status Ok() { return {}; }

template <typename... Args>
std::unexpected<Error> MakeError(ErrorCode code, fmt::format_string<Args...> format,
                                 Args&&... args) {
  return std::unexpected(Error(code, fmt::format(format, std::forward<Args>(args)...)));
}

// Error from the current errno (or `errnum`) for an operation on a named thing:
// "write 'session/frame_000001.png': No space left on device". ENOSPC maps to kDiskFull,
// ENOENT to kNotFound, EACCES/EPERM to kPermission, ENODEV/ENXIO to kDisconnected.
Error ErrnoError(std::string_view operation, std::string_view what, int errnum);

// A program's last resort, for the catch (...) around its main: prints the exception in flight
// as "PROGRAM: error: WHAT" and returns the exit status 1.
int ReportEscapedException(std::string_view program) noexcept;

}  // namespace toile

// Propagates the error of an expression returning Status or Result<T>.
#define TOILE_RETURN_IF_ERROR(expr)                             \
  do {                                                          \
    if (auto toile_status_ = (expr); !toile_status_) {          \
      return std::unexpected(std::move(toile_status_).error()); \
    }                                                           \
  } while (false)

#define TOILE_CONCAT_INNER_(a, b) a##b
#define TOILE_CONCAT_(a, b) TOILE_CONCAT_INNER_(a, b)
// TOILE_ASSIGN_OR_RETURN(auto value, Fallible()); declares `value` or returns the error.
#define TOILE_ASSIGN_OR_RETURN(lhs, expr) \
  TOILE_ASSIGN_OR_RETURN_IMPL_(TOILE_CONCAT_(toile_result_, __LINE__), lhs, expr)
#define TOILE_ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr)        \
  auto tmp = (expr);                                        \
  if (!tmp) return std::unexpected(std::move(tmp).error()); \
  lhs = std::move(*tmp)
