// Names of an enum's values: the one table that configuration files, messages and reports read
// (EnumToString, EnumFromString, EnumChoices).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>

namespace toile {

// Specialise with
//   template <> struct EnumNames<Mode> {
//     static constexpr std::pair<Mode, std::string_view> kValues[] = {{Mode::kA, "a"}, ...};
//   };
template <typename E>
struct EnumNames;

template <typename E>
concept NamedEnum = std::is_enum_v<E> && requires {
  EnumNames<E>::kValues;
};

template <NamedEnum E>
std::string_view EnumToString(E value) {
  for (const auto& [v, name] : EnumNames<E>::kValues) {
    if (v == value) return name;
  }
  return "?";
}

template <NamedEnum E>
std::optional<E> EnumFromString(std::string_view text) {
  for (const auto& [v, name] : EnumNames<E>::kValues) {
    if (name == text) return v;
  }
  return std::nullopt;
}

template <NamedEnum E>
std::string EnumChoices() {
  std::string out;
  for (const auto& [v, name] : EnumNames<E>::kValues) {
    if (!out.empty()) out += ", ";
    out += name;
  }
  return out;
}

}  // namespace toile
