// toiled's tests on the small simulated rig: its rig file (tests/sim/data/small-rig.yaml) at one
// sample a pixel, and toiled's configuration for it.
#pragma once

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace toile::testing {

struct SmallRig {
  int frame_interval_ms = 0;  // the camera's frame period; 0: as fast as it renders
  std::string rings = "[{elevation_deg: 40, count: 6}]";  // the reflectance scan's lamps
  std::string camera_extra;  // appended inside the camera's section (", faults: {...}")
  std::string extra;         // appended to the configuration (whole sections)
};

// Writes DIR/rig.yaml and DIR/toiled.yaml; returns the latter.
inline std::filesystem::path WriteSmallRig(const std::filesystem::path& dir,
                                           const SmallRig& rig = {}) {
  std::ifstream in(std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/small-rig.yaml");
  std::stringstream text;
  text << in.rdbuf();
  std::string rig_file = text.str();
  const std::string spp = "  samples_per_pixel: 4\n";
  std::string replacement = "  samples_per_pixel: 1\n";
  if (rig.frame_interval_ms > 0)
    replacement += "  frame_interval_ms: " + std::to_string(rig.frame_interval_ms) + "\n";
  rig_file.replace(rig_file.find(spp), spp.size(), replacement);
  std::ofstream(dir / "rig.yaml") << rig_file;
  std::ofstream(dir / "toiled.yaml")
      << "devices:\n"
      << "  camera: {driver: sim, rig: rig.yaml, serial: CAM" << rig.camera_extra << "}\n"
      << "  projector: {driver: sim, rig: rig.yaml}\n"
      << "  arm: {driver: sim, rig: rig.yaml}\n"
      << "scan:\n"
      << "  geometry_exposures_us: [4000]\n"
      << "  reflectance_exposures_us: [5000]\n"
      << "  phase_steps: 4\n"
      << "  rings: " << rig.rings << "\n"
      << "storage: {margin_mb: 1}\n"
      << rig.extra;
  return dir / "toiled.yaml";
}

}  // namespace toile::testing
