// What the fuzz targets share: a property check that stops the process, and a scratch folder.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string_view>

#include "toile/core/log.h"

namespace toile::fuzz {

// A property that must hold: when it does not, say which and stop (libFuzzer keeps the input).
inline void Require(bool holds, std::string_view what) {
  if (holds) return;
  std::fprintf(stderr, "fuzz property broken: %.*s\n", int(what.size()), what.data());
  std::abort();
}

// A folder of this process's own, made once, emptied by the caller as it needs.
inline const std::filesystem::path& Scratch() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d =
        std::filesystem::temp_directory_path() / ("toile-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    (void)SetLogLevels("off");
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(Scratch(), ec);
    });
    return d;
  }();
  return dir;
}

inline void WriteFile(const std::filesystem::path& path, const uint8_t* data, size_t size) {
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), std::streamsize(size));
}

}  // namespace toile::fuzz
