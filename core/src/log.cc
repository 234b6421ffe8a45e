#include "toile/core/log.h"

#include <spdlog/sinks/stdout_color_sinks.h>

#include <cstdlib>
#include <map>
#include <mutex>
#include <string>

namespace toile {
namespace {

struct LevelSpec {
  spdlog::level::level_enum default_level = spdlog::level::info;
  std::map<std::string, spdlog::level::level_enum, std::less<>> per_logger;

  // The level of the longest name given that is `name` or a dotted prefix of it: "drivers"
  // sets "drivers.aravis" too, unless "drivers.aravis" is given.
  spdlog::level::level_enum For(std::string_view name) const {
    for (std::string_view prefix = name;;) {
      if (auto it = per_logger.find(prefix); it != per_logger.end()) return it->second;
      const size_t dot = prefix.rfind('.');
      if (dot == std::string_view::npos) return default_level;
      prefix = prefix.substr(0, dot);
    }
  }
};

Result<spdlog::level::level_enum> ParseLevel(std::string_view text) {
  for (int i = 0; i < spdlog::level::n_levels; ++i) {
    auto level = static_cast<spdlog::level::level_enum>(i);
    if (text == spdlog::level::to_string_view(level)) return level;
  }
  if (text == "warn" || text == "warning") return spdlog::level::warn;
  if (text == "err" || text == "error") return spdlog::level::err;
  return MakeError(ErrorCode::kInvalidArgument,
                   "log level '{}' is not one of trace, debug, info, warn, error, critical, off",
                   text);
}

Result<LevelSpec> ParseSpec(std::string_view spec) {
  LevelSpec result;
  size_t start = 0;
  while (start <= spec.size()) {
    size_t end = spec.find(',', start);
    if (end == std::string_view::npos) end = spec.size();
    std::string_view part = spec.substr(start, end - start);
    start = end + 1;
    if (part.empty()) continue;
    size_t eq = part.find('=');
    if (eq == std::string_view::npos) {
      TOILE_ASSIGN_OR_RETURN(result.default_level, ParseLevel(part));
    } else {
      if (eq == 0) {
        return MakeError(ErrorCode::kInvalidArgument, "log spec part '{}' has no logger name",
                         part);
      }
      TOILE_ASSIGN_OR_RETURN(auto level, ParseLevel(part.substr(eq + 1)));
      result.per_logger[std::string(part.substr(0, eq))] = level;
    }
  }
  return result;
}

struct Registry {
  std::mutex mutex;
  LevelSpec spec;
  std::shared_ptr<spdlog::sinks::sink> sink =
      std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
  std::map<std::string, std::shared_ptr<spdlog::logger>, std::less<>> loggers;

  std::string env_error;  // reported once, by the first logger created

  Registry() {
    if (const char* env = std::getenv("TOILE_LOG_LEVEL")) {
      if (auto parsed = ParseSpec(env)) {
        spec = *parsed;
      } else {
        env_error = parsed.error().message();
      }
    }
  }
};

Registry& GetRegistry() {
  static Registry registry;
  return registry;
}

}  // namespace

std::shared_ptr<spdlog::logger> Logger(std::string_view module) {
  Registry& registry = GetRegistry();
  std::lock_guard lock(registry.mutex);
  auto it = registry.loggers.find(module);
  if (it != registry.loggers.end()) return it->second;
  auto logger = std::make_shared<spdlog::logger>(std::string(module), registry.sink);
  logger->set_level(registry.spec.For(module));
  logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%-5l%$ [%n] %v");
  registry.loggers.emplace(std::string(module), logger);
  if (!registry.env_error.empty()) {
    logger->warn("TOILE_LOG_LEVEL ignored: {}", registry.env_error);
    registry.env_error.clear();
  }
  return logger;
}

Status SetLogLevels(std::string_view spec) {
  TOILE_ASSIGN_OR_RETURN(LevelSpec parsed, ParseSpec(spec));
  Registry& registry = GetRegistry();
  std::lock_guard lock(registry.mutex);
  registry.spec = std::move(parsed);
  for (auto& [name, logger] : registry.loggers) logger->set_level(registry.spec.For(name));
  return Ok();
}

}  // namespace toile
