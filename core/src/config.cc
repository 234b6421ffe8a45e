#include "toile/core/config.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <set>
#include <utility>
#include <vector>

#include "toile/core/files.h"

namespace toile {
namespace {

std::string Describe(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Scalar:
      return fmt::format("'{}'", node.Scalar());
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a mapping";
    case YAML::NodeType::Null:
      return "nothing";
    default:
      return "an undefined value";
  }
}

// YAML forbids a key twice in one mapping, and yaml-cpp keeps the first silently: a second
// `plans:` would be ignored. The walk is bounded in depth and size, since an alias can make a
// small text a huge tree, or one that contains itself.
Status RefuseDuplicateKeys(const YAML::Node& root, const std::string& source) {
  constexpr size_t kMaxNodes = 1'000'000;
  constexpr int kMaxDepth = 64;
  struct Pending {
    YAML::Node node;
    std::string path;
    int depth;
  };
  std::vector<Pending> pending{{root, "", 0}};
  for (size_t visited = 0; !pending.empty(); ++visited) {
    Pending next = std::move(pending.back());
    pending.pop_back();
    if (visited == kMaxNodes || next.depth > kMaxDepth) {
      return MakeError(ErrorCode::kParse,
                       "{}: more than {} values or {} levels of nesting (an alias to itself?)",
                       source, kMaxNodes, kMaxDepth);
    }
    auto child_path = [&next](std::string_view key) {
      return next.path.empty() ? std::string(key) : fmt::format("{}.{}", next.path, key);
    };
    if (next.node.IsSequence()) {
      for (size_t i = 0; i < next.node.size(); ++i)
        pending.push_back({next.node[i], fmt::format("{}[{}]", next.path, i), next.depth + 1});
    } else if (next.node.IsMap()) {
      std::set<std::string> keys;
      for (const auto& entry : next.node) {
        const std::string key = entry.first.IsScalar() ? entry.first.Scalar() : "?";
        if (entry.first.IsScalar() && !keys.insert(key).second) {
          const YAML::Mark mark = entry.first.Mark();
          return MakeError(ErrorCode::kParse, "{}:{}:{}: key '{}' appears twice", source,
                           mark.line + 1, mark.column + 1, child_path(key));
        }
        pending.push_back({entry.second, child_path(key), next.depth + 1});
      }
    }
  }
  return {};
}

Result<ConfigNode> Parse(std::string_view text, std::string name) {
  auto source = std::make_shared<ConfigSource>(ConfigSource{std::move(name)});
  try {
    YAML::Node root = YAML::Load(std::string(text));
    if (!root.IsDefined() || root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
    if (Status unique = RefuseDuplicateKeys(root, source->name); !unique)
      return std::unexpected(unique.error());
    return ConfigNode(root, "", source);
  } catch (const YAML::Exception& e) {
    return MakeError(ErrorCode::kParse, "{}:{}:{}: YAML syntax error: {}", source->name,
                     e.mark.line + 1, e.mark.column + 1, e.msg);
  }
}

}  // namespace

Result<ConfigNode> ConfigNode::LoadFile(const std::filesystem::path& path) {
  auto text = ReadFileText(path);
  if (!text) return std::unexpected(text.error().WithContext("reading configuration"));
  return Parse(*text, path.string());
}

Result<ConfigNode> ConfigNode::LoadString(std::string_view text, std::string_view source_name) {
  return Parse(text, std::string(source_name));
}

Result<ConfigNode> ConfigNode::FromJson(const nlohmann::json& json, std::string_view source_name) {
  return Parse(json.dump(), std::string(source_name));
}

std::string ConfigNode::Where() const {
  const YAML::Mark mark = node_.Mark();
  if (mark.is_null() || mark.line < 0) return source_->name;
  return fmt::format("{}:{}:{}", source_->name, mark.line + 1, mark.column + 1);
}

Error ConfigNode::MakeError(ErrorCode code, std::string_view message) const {
  if (path_.empty()) return Error(code, fmt::format("{}: {}", Where(), message), path_);
  return Error(code, fmt::format("{}: {}: {}", Where(), path_, message), path_);
}

std::string ConfigNode::ChildPath(std::string_view key) const {
  return path_.empty() ? std::string(key) : fmt::format("{}.{}", path_, key);
}

std::filesystem::path ConfigNode::PathFrom(const std::filesystem::path& path) const {
  return path.is_relative() ? std::filesystem::path(source_name()).parent_path() / path : path;
}

ConfigNode ConfigNode::Child(std::string_view key) const {
  if (!node_.IsMap()) return ConfigNode(YAML::Node(), ChildPath(key), source_);
  // Looked up through a const node, so a missing key is not inserted (yaml-cpp returns an
  // invalid node, which must not be assigned from).
  const YAML::Node& map = node_;
  const YAML::Node found = map[std::string(key)];
  return ConfigNode(found.IsDefined() ? found : YAML::Node(), ChildPath(key), source_);
}

ConfigNode ConfigNode::Element(size_t index) const {
  return ConfigNode(node_[index], fmt::format("{}[{}]", path_, index), source_);
}

ConfigReader::ConfigReader(ConfigNode node)
    : ConfigReader(std::move(node),
                   std::make_shared<std::map<std::string, std::string, std::less<>>>()) {}

ConfigReader::ConfigReader(
    ConfigNode node, std::shared_ptr<std::map<std::string, std::string, std::less<>>> positions)
    : node_(std::move(node)), positions_(std::move(positions)) {}

Status ConfigReader::Finish() {
  if (error_) return std::unexpected(*error_);
  if (!node_.yaml().IsMap()) return Ok();
  for (auto it = node_.yaml().begin(); it != node_.yaml().end(); ++it) {
    const std::string key = it->first.Scalar();
    if (consumed_.contains(key)) continue;
    std::string known;
    for (const auto& k : consumed_) known += (known.empty() ? "" : ", ") + k;
    const YAML::Mark mark = it->first.Mark();
    return MakeError(ErrorCode::kInvalidArgument,
                     "{}:{}:{}: unknown key '{}' (known keys here: {})", node_.source_name(),
                     mark.line + 1, mark.column + 1, node_.ChildPath(key), known);
  }
  return Ok();
}

Status ReadScalar(const ConfigNode& node, bool& value) {
  const YAML::Node& y = node.yaml();
  if (y.IsScalar()) {
    const std::string& s = y.Scalar();
    if (s == "true" || s == "True" || s == "yes" || s == "on") {
      value = true;
      return Ok();
    }
    if (s == "false" || s == "False" || s == "no" || s == "off") {
      value = false;
      return Ok();
    }
  }
  return std::unexpected(node.MakeError(
      ErrorCode::kInvalidArgument, fmt::format("expected true or false, found {}", Describe(y))));
}

Status ReadScalar(const ConfigNode& node, std::string& value) {
  if (!node.yaml().IsScalar()) {
    return std::unexpected(
        node.MakeError(ErrorCode::kInvalidArgument,
                       fmt::format("expected text, found {}", Describe(node.yaml()))));
  }
  value = node.yaml().Scalar();
  return Ok();
}

Status ReadScalar(const ConfigNode& node, double& value) {
  const YAML::Node& y = node.yaml();
  if (y.IsScalar()) {
    const std::string& s = y.Scalar();
    char* end = nullptr;
    errno = 0;
    double v = std::strtod(s.c_str(), &end);
    if (!s.empty() && end == s.c_str() + s.size() && errno == 0) {
      if (!std::isfinite(v)) {
        return std::unexpected(node.MakeError(ErrorCode::kInvalidArgument,
                                              fmt::format("'{}' is not a finite number", s)));
      }
      value = v;
      return Ok();
    }
    if (s == ".inf" || s == "-.inf" || s == ".nan") {
      return std::unexpected(node.MakeError(ErrorCode::kInvalidArgument,
                                            fmt::format("'{}' is not a finite number", s)));
    }
  }
  return std::unexpected(node.MakeError(ErrorCode::kInvalidArgument,
                                        fmt::format("expected a number, found {}", Describe(y))));
}

Status ReadScalar(const ConfigNode& node, float& value) {
  double v = 0;
  TOILE_RETURN_IF_ERROR(ReadScalar(node, v));
  value = static_cast<float>(v);
  return Ok();
}

Status ReadInteger(const ConfigNode& node, int64_t& value, int64_t lo, int64_t hi) {
  const YAML::Node& y = node.yaml();
  if (y.IsScalar()) {
    const std::string& s = y.Scalar();
    char* end = nullptr;
    errno = 0;
    long long v = std::strtoll(s.c_str(), &end, 10);
    if (!s.empty() && end == s.c_str() + s.size()) {
      if (errno == ERANGE || v < lo || v > hi) {
        return std::unexpected(node.MakeError(
            ErrorCode::kInvalidArgument, fmt::format("{} does not fit in [{}, {}]", s, lo, hi)));
      }
      value = v;
      return Ok();
    }
  }
  return std::unexpected(node.MakeError(ErrorCode::kInvalidArgument,
                                        fmt::format("expected an integer, found {}", Describe(y))));
}

nlohmann::json JsonWriter::YamlToJson(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Map: {
      nlohmann::json out = nlohmann::json::object();
      for (auto it = node.begin(); it != node.end(); ++it)
        out[it->first.Scalar()] = YamlToJson(it->second);
      return out;
    }
    case YAML::NodeType::Sequence: {
      nlohmann::json out = nlohmann::json::array();
      for (const auto& item : node) out.push_back(YamlToJson(item));
      return out;
    }
    case YAML::NodeType::Scalar: {
      const std::string& s = node.Scalar();
      if (node.Tag() == "!") return s;  // quoted in the source: a string
      if (s == "true") return true;
      if (s == "false") return false;
      char* end = nullptr;
      long long i = std::strtoll(s.c_str(), &end, 10);
      if (!s.empty() && end == s.c_str() + s.size()) return i;
      double d = std::strtod(s.c_str(), &end);
      if (!s.empty() && end == s.c_str() + s.size()) return d;
      return s;
    }
    default:
      return nullptr;
  }
}

namespace {
void EmitJson(YAML::Emitter& out, const nlohmann::json& json) {
  if (json.is_object()) {
    out << YAML::BeginMap;
    for (const auto& [k, v] : json.items()) {
      out << YAML::Key << k << YAML::Value;
      EmitJson(out, v);
    }
    out << YAML::EndMap;
  } else if (json.is_array()) {
    const bool flat =
        std::all_of(json.begin(), json.end(), [](const auto& v) { return v.is_primitive(); });
    out << (flat ? YAML::Flow : YAML::Block) << YAML::BeginSeq;
    for (const auto& v : json) EmitJson(out, v);
    out << YAML::EndSeq;
  } else if (json.is_string()) {
    out << json.get<std::string>();
  } else if (json.is_boolean()) {
    out << json.get<bool>();
  } else if (json.is_number_integer()) {
    out << json.get<int64_t>();
  } else if (json.is_number()) {
    out << fmt::format("{}", json.get<double>());  // shortest text that reads back exactly
  } else {
    out << YAML::Null;
  }
}
}  // namespace

std::string JsonToYaml(const nlohmann::json& json) {
  YAML::Emitter out;
  EmitJson(out, json);
  return std::string(out.c_str()) + "\n";
}

}  // namespace toile
