// Validation of options structs. Each options struct has `Status Validate() const` built with
// Check, whose errors name the field (as Error::key(), and in the message) and the constraint:
//
//   Status CameraOptions::Validate() const {
//     return Check().Positive("fx", fx).InRange("gain", gain, 0.0, 48.0)
//                   .Nested("distortion", distortion.Validate()).Done();
//   }
//   -> "fx = -3: must be > 0" with key "fx"; a config loader then adds "file.yaml:12: camera.".
#pragma once

#include <fmt/format.h>

#include <cmath>
#include <concepts>
#include <optional>
#include <string>
#include <string_view>

#include "toile/core/error.h"

namespace toile {

class Check {
 public:
  Check() = default;

  template <typename T>
  Check& Positive(std::string_view key, T value) {
    if (!(value > T(0))) Fail(key, fmt::format("{} = {}: must be > 0", key, value));
    return *this;
  }
  template <typename T>
  Check& NonNegative(std::string_view key, T value) {
    if (!(value >= T(0))) Fail(key, fmt::format("{} = {}: must be >= 0", key, value));
    return *this;
  }
  template <typename T>
  Check& AtLeast(std::string_view key, T value, T minimum) {
    if (!(value >= minimum)) Fail(key, fmt::format("{} = {}: must be >= {}", key, value, minimum));
    return *this;
  }
  template <typename T>
  Check& AtMost(std::string_view key, T value, T maximum) {
    if (!(value <= maximum)) Fail(key, fmt::format("{} = {}: must be <= {}", key, value, maximum));
    return *this;
  }
  // lo <= value <= hi
  template <typename T>
  Check& InRange(std::string_view key, T value, T lo, T hi) {
    if (!(value >= lo && value <= hi))
      Fail(key, fmt::format("{} = {}: must be in [{}, {}]", key, value, lo, hi));
    return *this;
  }
  // lo < value < hi
  template <typename T>
  Check& InOpenRange(std::string_view key, T value, T lo, T hi) {
    if (!(value > lo && value < hi))
      Fail(key, fmt::format("{} = {}: must be in ({}, {})", key, value, lo, hi));
    return *this;
  }
  Check& Finite(std::string_view key, double value) {
    if (!std::isfinite(value))
      Fail(key, fmt::format("{} = {}: must be a finite number", key, value));
    return *this;
  }
  Check& NotEmpty(std::string_view key, std::string_view value) {
    if (value.empty()) Fail(key, fmt::format("{}: must not be empty", key));
    return *this;
  }
  // A free-form constraint: `message` says what is required, e.g. "must be below max_exposure_us".
  Check& That(bool condition, std::string_view key, std::string_view message) {
    if (!condition) Fail(key, fmt::format("{}: {}", key, message));
    return *this;
  }
  // The result of a nested options struct's Validate(), its key prefixed with `key.`.
  Check& Nested(std::string_view key, const Status& nested) {
    if (!nested && !error_) {
      const Error& e = nested.error();
      std::string full_key =
          e.key().empty() ? std::string(key) : fmt::format("{}.{}", key, e.key());
      error_ = Error(e.code(), fmt::format("{}.{}", key, e.message()), full_key);
    }
    return *this;
  }

  bool ok() const { return !error_.has_value(); }
  Status Done() const {
    if (error_) return std::unexpected(*error_);
    return Ok();
  }

 private:
  void Fail(std::string_view key, std::string message) {
    if (!error_) error_ = Error(ErrorCode::kInvalidArgument, std::move(message), std::string(key));
  }
  std::optional<Error> error_;
};

}  // namespace toile
