// toile demo end to end on a small simulated painting: the fake GigE Vision camera and the Modbus
// TCP arm on loopback, toiled's scan and processing, the summary checked against thresholds.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <nlohmann/json.hpp>

#include "../core/test_dir.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"

namespace toile {
namespace {

// The small rig's 200 x 160 camera cannot calibrate itself reliably (two of its board poses
// leave the field, and its 5 mm sphere's highlights are a few DN at 8 bits), so this run borrows
// the simulator's calibration; `make demo` calibrates the default rig from its own captures.
TEST(Demo, TheMainJobRunsThroughItsProtocolPeersAndMeetsItsThresholds) {
  testing::TempDir dir;
  const std::string command = fmt::format(
      "{}/daemon/toile demo --rig {}/etc/sim-rig-small.yaml --truth-calibration --out {} > {} "
      "2>&1",
      TOILE_BINARY_DIR, TOILE_SOURCE_DIR, dir.path().string(), (dir / "log").string());
  const int status = std::system(command.c_str());
  const auto log = ReadFileText(dir / "log");
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << (log ? *log : "");
  EXPECT_NE(log->find("relief"), std::string::npos) << "the summary is printed";

  auto text = ReadFileText(dir / "summary.json");
  ASSERT_TRUE(text) << text.error().message();
  const auto s = nlohmann::json::parse(*text);
  std::cout << s.dump(2) << "\n";
  // The plan of sim-rig-small.yaml: 2 exposures x 42 patterns, then 24 lamp positions x 1 exposure
  // and the ambient frame.
  EXPECT_EQ(s["frames"], 109);
  EXPECT_GE(s["valid_fraction"].get<double>(), 0.99) << "canvas pixels measured";
  EXPECT_LE(s["relief_median_um"].get<double>(), 40);
  EXPECT_LE(s["relief_rms_um"].get<double>(), 100);
  // Normal to the true surface a point is never further than along its ray.
  EXPECT_GT(s["relief_to_surface_rms_um"].get<double>(), 0);
  EXPECT_LE(s["relief_to_surface_rms_um"].get<double>(), s["relief_rms_um"].get<double>());
  EXPECT_GE(s["fitted_fraction"].get<double>(), 0.85);
  EXPECT_EQ(s["held_out_lights"], 3);
  EXPECT_GE(s["held_out_psnr_db"].get<double>(), 15);
  EXPECT_EQ(s["held_out_by_light"].size(), 3u);
  // The same fit on the truth's geometry and calibration bounds what the measured geometry can
  // give (measured: 25.3 against 31.6 dB; the default painting's, 27.9 against 28.6).
  const auto& bound = s["truth_geometry"];
  EXPECT_EQ(bound["held_out_by_light"].size(), 3u);
  EXPECT_GT(bound["held_out_psnr_db"].get<double>(), s["held_out_psnr_db"].get<double>());
  EXPECT_GT(s["boxes"].get<int>(), 0);
  // Fusion against the structured light alone, on the same scan and the same held-out lights
  // (measured: median 20.6 -> 12.4 um, normals 15.2 -> 12.9 deg, 19.7 -> 22.8 dB; the small
  // painting's 0.14 mm texels hold its strokes' flanks in one or two, hence the degrees).
  const auto& alone = s["structured_light"];
  EXPECT_TRUE(s["fused"].get<bool>());
  EXPECT_LT(s["relief_median_um"].get<double>(),
            alone["heightfield_relief_median_um"].get<double>());
  EXPECT_LT(s["normal_rms_deg"].get<double>(), alone["heightfield_normal_rms_deg"].get<double>());
  EXPECT_GT(s["held_out_psnr_db"].get<double>(), alone["held_out_psnr_db"].get<double>() + 0.3);
  EXPECT_LE(s["copy_bytes_per_texel"].get<double>(), 20);
  // With the exact calibration the best similarity onto the truth is nearly none, and the
  // relief (the form) and the absolute error nearly agree.
  EXPECT_EQ(s["calibration"]["file"], "the simulator's exact calibration");
  const auto& absolute = s["absolute"];
  EXPECT_LT(std::abs(absolute["similarity"]["scale_ppm"].get<double>()), 200);
  EXPECT_LE(s["relief_rms_um"].get<double>(), absolute["rms_um"].get<double>() * 1.05);
  EXPECT_GE(s["relief_rms_um"].get<double>(), absolute["rms_um"].get<double>() * 0.7);
  for (const char* stage : {"scan", "decode", "heightfield", "fuse", "fit", "copy", "total"})
    EXPECT_TRUE(s["seconds"].contains(stage)) << stage;
  // The copy's renders against the truth copy's at Tables 1-2's six views: the pixels that stand
  // out from all their neighbours more than the truth's most isolated one (sparkles). The goal
  // is none (issue 24). Measured here: 36 and 37 in all before the lobe's peak was bounded over
  // every view, 11 and 9 after, 6 and 4 with the bound at 10 x the brightest sample (not 100),
  // 1 and 3 with |Cx|, |Cy| at most 1.5 (not 3). This guards against their return.
  ASSERT_EQ(s["renders"].size(), 6u);
  size_t sparkles = 0;
  for (const auto& r : s["renders"]) {
    EXPECT_GE(r["truth_isolated_max_excess"].get<double>(), 0) << r.dump();
    EXPECT_LE(r["isolated_max_excess"].get<double>(), 1) << r.dump();
    sparkles += r["isolated_above_truth"].get<size_t>();
    // The copy's render against the truth copy's, registered (issue 24 asks 35 dB of the default
    // painting; this one's 0.14 mm pixels blur its strokes: measured 16.5-26.2 dB).
    EXPECT_GE(r["psnr_db"].get<double>(), 15) << r.dump();
  }
  EXPECT_LE(sparkles, 6u) << s["renders"].dump();

  // The paper's Tables 1 and 2 on the demo's copy: a PSNR in every cell, none NaN.
  const std::string bench = fmt::format(
      "{}/daemon/toile bench-render {} --backend gl --width 160 --height 120 --frames 1 > {} 2>&1",
      TOILE_BINARY_DIR, (dir / "session" / "products" / "copy").string(),
      (dir / "bench.log").string());
  const int benched = std::system(bench.c_str());
  const auto tables = ReadFileText(dir / "bench.log");
  ASSERT_TRUE(WIFEXITED(benched) && WEXITSTATUS(benched) == 0) << (tables ? *tables : "");
  EXPECT_EQ(tables->find("nan"), std::string::npos) << *tables;
  size_t psnrs = 0;
  for (size_t at = tables->find(" dB"); at != std::string::npos; at = tables->find(" dB", at + 1))
    ++psnrs;
  EXPECT_EQ(psnrs, 24u + 15u) << "Table 1: 6 views x 4 modes against the mesh; Table 2: 5 x 3\n"
                              << *tables;

  // Figure 1: three panels side by side.
  auto figure = ReadImage(dir / "figure1.png");
  ASSERT_TRUE(figure) << figure.error().message();
  const int width = std::visit([](const auto&im) { return im.width(); }, *figure),
            height = std::visit([](const auto&im) { return im.height(); }, *figure);
  EXPECT_GE(width, 3 * height);
}

}  // namespace
}  // namespace toile
