// Configuration: YAML files read into typed options structs with defaults.
//
// An options struct lists its fields once, in a `Fields` template, and that one list serves
// reading (YAML, or JSON through YAML), writing (YAML text, JSON snapshots for recordings) and
// documentation of the keys:
//
//   struct LampOptions {
//     double intensity_w = 10;
//     bool on = false;
//     template <typename V> void Fields(V& v) { v("intensity_w", intensity_w); v("on", on); }
//     Status Validate() const { return Check().Positive("intensity_w", intensity_w).Done(); }
//   };
//   auto lamp = LoadConfigFile<LampOptions>("lamp.yaml");
//
// Unknown keys are errors. Every error names the file, the line, the dotted key and what was
// wrong: "lamp.yaml:3:14: intensity_w = -1: must be > 0".
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <concepts>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "toile/core/enum_names.h"
#include "toile/core/error.h"

namespace toile {

namespace config_detail {
template <typename T>
struct IsVector : std::false_type {};
template <typename T, typename A>
struct IsVector<std::vector<T, A>> : std::true_type {};
template <typename T>
struct IsArray : std::false_type {};
template <typename T, size_t N>
struct IsArray<std::array<T, N>> : std::true_type {};
template <typename T>
struct IsOptional : std::false_type {};
template <typename T>
struct IsOptional<std::optional<T>> : std::true_type {};
template <typename T>
struct IsStringMap : std::false_type {};
template <typename T>
struct IsStringMap<std::map<std::string, T, std::less<>>> : std::true_type {};
template <typename T>
struct IsStringMap<std::map<std::string, T>> : std::true_type {};
}  // namespace config_detail

// Where a configuration document came from.
struct ConfigSource {
  std::string name;  // a file path, or a label such as "<embedded default>"
};

// A YAML node with its dotted key path and its source, for error messages.
class ConfigNode {
 public:
  ConfigNode() = default;
  ConfigNode(YAML::Node node, std::string path, std::shared_ptr<const ConfigSource> source)
      : node_(std::move(node)), path_(std::move(path)), source_(std::move(source)) {}

  static Result<ConfigNode> LoadFile(const std::filesystem::path& path);
  static Result<ConfigNode> LoadString(std::string_view text, std::string_view source_name);
  // A JSON value as a config node (JSON is YAML), e.g. a snapshot from a recording.
  static Result<ConfigNode> FromJson(const nlohmann::json& json, std::string_view source_name);

  const YAML::Node& yaml() const { return node_; }
  const std::string& path() const { return path_; }
  const std::string& source_name() const { return source_->name; }
  bool defined() const { return node_.IsDefined() && !node_.IsNull(); }

  // "file.yaml:12:5" (1-based) or "file.yaml" when the node has no position.
  std::string Where() const;
  // "file.yaml:12:5: <path>: <message>"-style error about this node.
  Error MakeError(ErrorCode code, std::string_view message) const;
  ConfigNode Child(std::string_view key) const;
  ConfigNode Element(size_t index) const;
  std::string ChildPath(std::string_view key) const;
  // A path given in this node's document: a relative one is taken from the directory of the file
  // the document was read from.
  std::filesystem::path PathFrom(const std::filesystem::path& path) const;

 private:
  YAML::Node node_;
  std::string path_;
  std::shared_ptr<const ConfigSource> source_ = std::make_shared<ConfigSource>();
};

// Reads fields out of a mapping node; the visitor handed to `Fields`.
class ConfigReader {
 public:
  explicit ConfigReader(ConfigNode node);

  // An optional field: left at its default when the key is absent.
  template <typename T>
  void operator()(std::string_view key, T& value) {
    Field(key, value, /*required=*/false);
  }
  // A field that must be present.
  template <typename T>
  void Required(std::string_view key, T& value) {
    Field(key, value, /*required=*/true);
  }

  // Finishes reading: reports the first error, or the first key that no field consumed.
  Status Finish();

  // Where each key read was found (dotted path -> "file:line:col"), for Validate() errors.
  const std::map<std::string, std::string, std::less<>>& positions() const { return *positions_; }

 private:
  ConfigReader(ConfigNode node,
               std::shared_ptr<std::map<std::string, std::string, std::less<>>> positions);

  template <typename T>
  void Field(std::string_view key, T& value, bool required) {
    consumed_.insert(std::string(key));
    if (error_) return;
    ConfigNode child = node_.Child(key);
    if (!child.defined()) {
      if (required)
        SetError(
            node_.MakeError(ErrorCode::kNotFound, fmt::format("missing required key '{}'", key)));
      return;
    }
    (*positions_)[child.path()] = child.Where();
    if (auto status = ReadValue(child, value); !status) SetError(status.error());
  }

  template <typename T>
  Status ReadValue(const ConfigNode& node, T& value);

  void SetError(Error error) {
    if (!error_) error_ = std::move(error);
  }

  ConfigNode node_;
  std::set<std::string, std::less<>> consumed_;
  std::optional<Error> error_;
  std::shared_ptr<std::map<std::string, std::string, std::less<>>> positions_;
};

Status ReadScalar(const ConfigNode& node, bool& value);
Status ReadScalar(const ConfigNode& node, std::string& value);
Status ReadScalar(const ConfigNode& node, double& value);
Status ReadScalar(const ConfigNode& node, float& value);
Status ReadInteger(const ConfigNode& node, int64_t& value, int64_t lo, int64_t hi);

template <typename T>
Status ConfigReader::ReadValue(const ConfigNode& node, T& value) {
  using namespace config_detail;
  if constexpr (std::same_as<T, bool> || std::same_as<T, std::string> || std::floating_point<T>) {
    return ReadScalar(node, value);
  } else if constexpr (std::integral<T>) {
    int64_t v = 0;
    TOILE_RETURN_IF_ERROR(
        ReadInteger(node, v, static_cast<int64_t>(std::numeric_limits<T>::min()),
                    static_cast<int64_t>(std::min<uint64_t>(std::numeric_limits<T>::max(),
                                                            std::numeric_limits<int64_t>::max()))));
    value = static_cast<T>(v);
    return Ok();
  } else if constexpr (NamedEnum<T>) {
    std::string text;
    TOILE_RETURN_IF_ERROR(ReadScalar(node, text));
    auto parsed = EnumFromString<T>(text);
    if (!parsed) {
      return std::unexpected(
          node.MakeError(ErrorCode::kInvalidArgument,
                         fmt::format("'{}' is not one of: {}", text, EnumChoices<T>())));
    }
    value = *parsed;
    return Ok();
  } else if constexpr (IsOptional<T>::value) {
    typename T::value_type inner{};
    if (value) inner = *value;
    TOILE_RETURN_IF_ERROR(ReadValue(node, inner));
    value = std::move(inner);
    return Ok();
  } else if constexpr (IsVector<T>::value || IsArray<T>::value) {
    if (!node.yaml().IsSequence()) {
      return std::unexpected(node.MakeError(ErrorCode::kInvalidArgument, "expected a list"));
    }
    const size_t n = node.yaml().size();
    if constexpr (IsArray<T>::value) {
      if (n != value.size()) {
        return std::unexpected(
            node.MakeError(ErrorCode::kInvalidArgument,
                           fmt::format("expected a list of {} values, found {}", value.size(), n)));
      }
    } else {
      value.assign(n, typename T::value_type{});
    }
    for (size_t i = 0; i < n; ++i) TOILE_RETURN_IF_ERROR(ReadValue(node.Element(i), value[i]));
    return Ok();
  } else if constexpr (IsStringMap<T>::value) {
    if (!node.yaml().IsMap())
      return std::unexpected(node.MakeError(ErrorCode::kInvalidArgument, "expected a mapping"));
    value.clear();
    for (auto it = node.yaml().begin(); it != node.yaml().end(); ++it) {
      std::string key = it->first.as<std::string>();
      typename T::mapped_type item{};
      TOILE_RETURN_IF_ERROR(ReadValue(node.Child(key), item));
      value.emplace(std::move(key), std::move(item));
    }
    return Ok();
  } else if constexpr (std::same_as<T, ConfigNode>) {
    value = node;  // kept raw, read later by whoever knows its schema (e.g. a device driver)
    return Ok();
  } else {
    if (!node.yaml().IsMap())
      return std::unexpected(node.MakeError(ErrorCode::kInvalidArgument, "expected a mapping"));
    ConfigReader nested(node, positions_);
    value.Fields(nested);
    return nested.Finish();
  }
}

// Writes fields into JSON; the visitor handed to `Fields` for snapshots.
class JsonWriter {
 public:
  template <typename T>
  void operator()(std::string_view key, const T& value) {
    if constexpr (config_detail::IsOptional<T>::value) {
      if (!value) return;  // absent stays absent
    }
    json_[std::string(key)] = ToJson(value);
  }
  template <typename T>
  void Required(std::string_view key, const T& value) {
    (*this)(key, value);
  }
  nlohmann::json Take() { return std::move(json_); }

  template <typename T>
  static nlohmann::json ToJson(const T& value) {
    using namespace config_detail;
    if constexpr (std::same_as<T, bool> || std::same_as<T, std::string> ||
                  std::is_arithmetic_v<T>) {
      return value;
    } else if constexpr (NamedEnum<T>) {
      return std::string(EnumToString(value));
    } else if constexpr (IsOptional<T>::value) {
      return value ? ToJson(*value) : nlohmann::json();
    } else if constexpr (IsVector<T>::value || IsArray<T>::value) {
      nlohmann::json out = nlohmann::json::array();
      for (const auto& item : value) out.push_back(ToJson(item));
      return out;
    } else if constexpr (IsStringMap<T>::value) {
      nlohmann::json out = nlohmann::json::object();
      for (const auto& [k, item] : value) out[k] = ToJson(item);
      return out;
    } else if constexpr (std::same_as<T, ConfigNode>) {
      return YamlToJson(value.yaml());
    } else {
      JsonWriter nested;
      const_cast<T&>(value).Fields(nested);  // the writer only reads
      return nested.Take();
    }
  }
  static nlohmann::json YamlToJson(const YAML::Node& node);

 private:
  nlohmann::json json_ = nlohmann::json::object();
};

// Reads a whole options struct from a node and validates it; Validate() errors get the line
// of the key they name.
template <typename T>
Result<T> ReadConfig(const ConfigNode& node, T value = T{}) {
  if (!node.yaml().IsMap())
    return std::unexpected(node.MakeError(ErrorCode::kInvalidArgument, "expected a mapping"));
  ConfigReader reader(node);
  value.Fields(reader);
  TOILE_RETURN_IF_ERROR(reader.Finish());
  if (auto valid = value.Validate(); !valid) {
    const Error& e = valid.error();
    std::string full_key =
        node.path().empty() || e.key().empty() ? e.key() : node.ChildPath(e.key());
    // The line of the named key, else of its closest enclosing key that was read.
    std::string where = node.Where();
    for (std::string k = full_key; !k.empty();) {
      if (auto it = reader.positions().find(k); it != reader.positions().end()) {
        where = it->second;
        break;
      }
      size_t dot = k.rfind('.');
      k = dot == std::string::npos ? std::string() : k.substr(0, dot);
    }
    std::string prefix = node.path().empty() ? "" : node.path() + ".";
    return std::unexpected(
        Error(e.code(), fmt::format("{}: {}{}", where, prefix, e.message()), full_key));
  }
  return value;
}

template <typename T>
Result<T> LoadConfigFile(const std::filesystem::path& path, T defaults = T{}) {
  TOILE_ASSIGN_OR_RETURN(ConfigNode node, ConfigNode::LoadFile(path));
  return ReadConfig<T>(node, std::move(defaults));
}

template <typename T>
Result<T> LoadConfigString(std::string_view text, std::string_view source_name, T defaults = T{}) {
  TOILE_ASSIGN_OR_RETURN(ConfigNode node, ConfigNode::LoadString(text, source_name));
  return ReadConfig<T>(node, std::move(defaults));
}

template <typename T>
nlohmann::json ToJson(const T& options) {
  return JsonWriter::ToJson(options);
}

// YAML text of a JSON value (block style), e.g. to write an options struct back out.
std::string JsonToYaml(const nlohmann::json& json);

}  // namespace toile
