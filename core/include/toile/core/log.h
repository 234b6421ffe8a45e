// Logging: one named spdlog logger per module ("core", "sim", "drivers.aravis", ...), all
// writing to stderr. Library code never prints; it logs through these.
//
// Levels come from, in increasing priority: the default (info), the environment variable
// TOILE_LOG_LEVEL, then SetLogLevels() (e.g. from a config file). Both take a spec such as
// "warn" (every logger) or "info,sim=debug,drivers.aravis=trace" (a default, then per logger).
// A name sets the loggers below it too ("drivers" sets "drivers.v4l2"); the longest given wins.
#pragma once

#include <spdlog/spdlog.h>

#include <memory>
#include <string_view>

#include "toile/core/error.h"

namespace toile {

// The logger for `module`, created on first use with the configured level.
std::shared_ptr<spdlog::logger> Logger(std::string_view module);

// Applies a level spec to existing and future loggers. Errors name the bad part of the spec.
Status SetLogLevels(std::string_view spec);

}  // namespace toile
