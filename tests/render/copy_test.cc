// The digital copy's format: compactness, round trip, refusals, mesh export.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../core/test_dir.h"
#include "toile/core/files.h"
#include "truth_copy.h"

namespace toile::processing {
namespace {

using render::testing::DefaultCopy;
using render::testing::SmallCopy;

void ExpectSame(const DigitalCopy& a, const DigitalCopy& b) {
  ASSERT_EQ(a.boxes.size(), b.boxes.size());
  for (auto image :
       {&DigitalCopy::geometry, &DigitalCopy::rho_d, &DigitalCopy::rho_s, &DigitalCopy::lobe}) {
    const auto va = (a.*image).values(), vb = (b.*image).values();
    ASSERT_EQ(va.size(), vb.size());
    EXPECT_TRUE(std::equal(va.begin(), va.end(), vb.begin()));  // half in memory = half on disk
  }
  EXPECT_EQ(a.manifest.bump_plane_mm, b.manifest.bump_plane_mm);
  EXPECT_EQ(a.manifest.provenance, b.manifest.provenance);
}

TEST(Copy, DefaultPaintingCostsAtMostTwentyBytesATexelAndRoundTrips) {
  auto copy = DefaultCopy();
  ASSERT_TRUE(copy);
  auto measured = MeasureCopyCompressions(*copy);
  ASSERT_TRUE(measured);
  for (const auto& m : *measured) {
    std::string line = fmt::format("{:>8}:", m.texture);
    for (auto [c, bytes] : m.bytes)
      line += fmt::format(" {} {:.2f}", EnumToString(c), bytes / double(copy->Texels()));
    std::cout << line << " bytes/texel\n";
  }
  toile::testing::TempDir dir("copy");
  auto report = WriteCopy(dir.path() / "copy", *copy);
  ASSERT_TRUE(report) << report.error().message();
  for (const auto& f : report->files)
    std::cout << fmt::format("{:>14} {:>6} {:>9} bytes\n", f.file, EnumToString(f.compression),
                             f.bytes);
  std::cout << fmt::format("{} x {} texels, {} boxes: {} bytes, {:.2f} bytes a texel\n",
                           copy->manifest.width, copy->manifest.height, copy->boxes.size(),
                           report->total_bytes, report->bytes_per_texel);
  EXPECT_LE(report->bytes_per_texel, 20);
  auto back = ReadCopy(dir.path() / "copy");
  ASSERT_TRUE(back) << back.error().message();
  ExpectSame(*copy, *back);
  // A fixed compression gives the same copy.
  auto piz = WriteCopy(dir.path() / "piz", *copy, CopyCompression::kPiz);
  ASSERT_TRUE(piz);
  EXPECT_GE(piz->total_bytes, report->total_bytes);
  auto back_piz = ReadCopy(dir.path() / "piz");
  ASSERT_TRUE(back_piz);
  ExpectSame(*copy, *back_piz);
}

// A version 1 copy (before blend.r) is read with the measure its K was set for.
TEST(Copy, AVersionOneCopyKeepsThePapersBlendMeasure) {
  auto copy = SmallCopy();
  ASSERT_TRUE(copy);
  EXPECT_EQ(copy->manifest.blend.r, BlendRatio::kParallax);
  toile::testing::TempDir dir("v1");
  const auto path = dir.path() / "copy";
  ASSERT_TRUE(WriteCopy(path, *copy));
  auto doc = nlohmann::json::parse(*ReadFileText(path / "manifest.json"));
  EXPECT_EQ(doc["blend"]["r"], "parallax");
  doc["format_version"] = 1;
  doc["blend"].erase("r");
  ASSERT_TRUE(WriteFileAtomic(path / "manifest.json", doc.dump()));
  auto back = ReadCopy(path);
  ASSERT_TRUE(back) << back.error().message();
  EXPECT_EQ(back->manifest.blend.r, BlendRatio::kIbOverCi);
  EXPECT_EQ(back->manifest.format_version, kCopyFormatVersion);
  EXPECT_EQ(back->manifest.blend.k, copy->manifest.blend.k);
}

// Each damage is refused with a message naming the file (and field).
TEST(Copy, RefusesADamagedCopyNamingWhatIsWrong) {
  auto copy = SmallCopy();
  ASSERT_TRUE(copy);
  toile::testing::TempDir dir("damaged");
  auto fresh = [&](const std::string& name) {
    auto path = dir.path() / name;
    EXPECT_TRUE(WriteCopy(path, *copy, CopyCompression::kZip));
    return path;
  };
  auto refused = [&](const std::filesystem::path& path, const std::string& expected) {
    auto r = ReadCopy(path);
    ASSERT_FALSE(r) << "accepted " << path;
    EXPECT_NE(r.error().message().find(expected), std::string::npos) << r.error().message();
  };
  auto edit_manifest = [&](const std::filesystem::path& path, auto edit) {
    auto doc = nlohmann::json::parse(*ReadFileText(path / "manifest.json"));
    edit(doc);
    ASSERT_TRUE(WriteFileAtomic(path / "manifest.json", doc.dump()));
  };
  {  // truncated texture
    const auto p = fresh("truncated");
    const auto size = std::filesystem::file_size(p / "rho_s.exr");
    std::filesystem::resize_file(p / "rho_s.exr", size / 2);
    refused(p, "rho_s.exr");
  }
  {  // one byte altered
    const auto p = fresh("flipped");
    std::fstream f(p / "lobe.exr", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(400);
    f.put('\x5a');
    f.close();
    refused(p, "lobe.exr");
  }
  {  // a texture missing
    const auto p = fresh("missing");
    std::filesystem::remove(p / "geometry.exr");
    refused(p, "geometry.exr");
  }
  {  // the manifest truncated
    const auto p = fresh("manifest");
    const auto size = std::filesystem::file_size(p / "manifest.json");
    std::filesystem::resize_file(p / "manifest.json", size / 3);
    refused(p, "manifest.json");
  }
  {  // not a copy
    const auto p = dir.path() / "other";
    std::filesystem::create_directories(p);
    ASSERT_TRUE(
        WriteFileAtomic(p / "manifest.json", std::string("{\"format\": \"something-else\"}")));
    refused(p, "not a Toile digital copy");
    refused(dir.path() / "nowhere", "nowhere");
    std::filesystem::create_directories(dir.path() / "empty");
    refused(dir.path() / "empty", "is not a digital copy: it has no manifest.json");
  }
  {  // a box outside the grid, a field missing, a field of the wrong type
    const auto p = fresh("box");
    edit_manifest(p, [&](nlohmann::json& doc) { doc["boxes"][0][0] = copy->manifest.width + 5; });
    refused(p, "boxes[0]");
    const auto q = fresh("field");
    edit_manifest(q, [](nlohmann::json& doc) { doc.erase("pitch_mm"); });
    refused(q, "pitch_mm");
    const auto r = fresh("type");
    edit_manifest(r, [](nlohmann::json& doc) { doc["width"] = "wide"; });
    refused(r, "width");
  }
  {  // a blend measure it does not know, a version it does not read
    const auto p = fresh("measure");
    edit_manifest(p, [](nlohmann::json& doc) { doc["blend"]["r"] = "guess"; });
    refused(p, "blend.r");
    const auto q = fresh("future");
    edit_manifest(q, [](nlohmann::json& doc) { doc["format_version"] = kCopyFormatVersion + 1; });
    refused(q, "format_version");
  }
  {  // NaN or an impossible value in memory is refused before anything is written
    DigitalCopy bad;
    bad.manifest = copy->manifest;
    bad.geometry = copy->geometry.Clone();
    bad.rho_d = copy->rho_d.Clone();
    bad.rho_s = copy->rho_s.Clone();
    bad.lobe = copy->lobe.Clone();
    bad.rho_d(3, 4, 1) = std::numeric_limits<float>::quiet_NaN();
    auto s = ValidateCopy(bad);
    ASSERT_FALSE(s);
    EXPECT_NE(s.error().message().find("rho_d"), std::string::npos) << s.error().message();
    EXPECT_FALSE(WriteCopy(dir.path() / "nan", bad));
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "nan" / "manifest.json"));
  }
}

TEST(Copy, AssemblesFromHolesAndRefusesMismatchedMaps) {
  auto copy = SmallCopy();
  ASSERT_TRUE(copy);
  const int w = copy->manifest.width, h = copy->manifest.height;
  Image<float> height(w, h, 1), normal(w, h, 3, 0.f);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      height(i, j) = copy->geometry(i, j, 0);
      normal(i, j, 2) = 1;
    }
  Image<uint8_t> valid(w, h, 1, uint8_t(255)), fitted(w, h, 1, uint8_t(255));
  for (int j = 10; j < 20; ++j)
    for (int i = 10; i < 30; ++i) {
      height(i, j) = std::numeric_limits<float>::quiet_NaN();
      fitted(i + 40, j) = 0;
    }
  CopySources s;
  s.height = height;
  s.valid = valid;
  s.normal = normal;
  s.rho_d = copy->rho_d;
  s.rho_s = copy->rho_s;
  s.lobe = copy->lobe;
  s.fitted = fitted;
  s.pitch_mm = copy->manifest.pitch_mm;
  auto assembled = AssembleCopy(s);
  ASSERT_TRUE(assembled) << assembled.error().message();
  EXPECT_TRUE(ValidateCopy(*assembled));
  EXPECT_TRUE(std::isfinite((*assembled).geometry(15, 15, 0)));
  s.rho_s = ConstImageView<float>(copy->rho_s.data(), w - 1, h, 3);
  auto mismatched = AssembleCopy(s);
  ASSERT_FALSE(mismatched);
  EXPECT_NE(mismatched.error().message().find("rho_s"), std::string::npos);
  s.rho_s = copy->rho_s;
  s.pitch_mm = 0;
  EXPECT_FALSE(AssembleCopy(s));
}

TEST(Copy, ExportsThePaintingAsPlyAndGltf) {
  auto copy = SmallCopy();
  ASSERT_TRUE(copy);
  toile::testing::TempDir dir("mesh");
  ASSERT_TRUE(WriteCopyPly(dir.path() / "painting.ply", *copy, 2));
  ASSERT_TRUE(WriteCopyGltf(dir.path() / "painting.glb", *copy, 2));
  const int columns = (copy->manifest.width + 1) / 2 + ((copy->manifest.width - 1) % 2 ? 1 : 0);
  const int rows = (copy->manifest.height + 1) / 2 + ((copy->manifest.height - 1) % 2 ? 1 : 0);
  const size_t vertices = size_t(columns) * rows, faces = 2 * size_t(columns - 1) * (rows - 1);
  // PLY: the header's counts and the body's size agree.
  auto ply = ReadFileBytes(dir.path() / "painting.ply");
  ASSERT_TRUE(ply);
  const std::string text(ply->begin(), ply->end());
  const size_t end = text.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  EXPECT_NE(text.find(fmt::format("element vertex {}\n", vertices)), std::string::npos);
  EXPECT_NE(text.find(fmt::format("element face {}\n", faces)), std::string::npos);
  EXPECT_EQ(ply->size() - (end + 11), vertices * 27 + faces * 13);
  // glTF: the container, its JSON and the buffer's length.
  auto glb = ReadFileBytes(dir.path() / "painting.glb");
  ASSERT_TRUE(glb);
  auto u32 = [&](size_t at) {
    uint32_t v;
    std::memcpy(&v, glb->data() + at, 4);
    return v;
  };
  EXPECT_EQ(u32(0), 0x46546C67u);
  EXPECT_EQ(u32(8), glb->size());
  const uint32_t json_length = u32(12);
  auto doc = nlohmann::json::parse(std::string(glb->begin() + 20, glb->begin() + 20 + json_length));
  EXPECT_EQ(doc["asset"]["version"], "2.0");
  EXPECT_EQ(doc["accessors"][0]["count"], vertices);
  EXPECT_EQ(doc["accessors"][3]["count"], 3 * faces);
  EXPECT_EQ(doc["buffers"][0]["byteLength"], u32(20 + json_length));
  EXPECT_FALSE(WriteCopyPly(dir.path() / "bad.ply", *copy, 0));
}

}  // namespace
}  // namespace toile::processing
