// The web export (issue 26): IIIF Image 3.0 level 0 and Presentation 3 with their required
// fields, every tile's pixels at every level, the OpenLIME layer's files, the Ward conversion.
#include "toile/render/web_export.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "../core/test_dir.h"
#include "toile/core/colorimetry.h"
#include "toile/core/image_io.h"
#include "truth_copy.h"

namespace toile::render {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::SmallCopy;

constexpr double kPi = 3.14159265358979323846;
const std::string kBase = "https://museum.example/copies/small";

json ReadJson(const fs::path& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  return json::parse(in, nullptr, /*allow_exceptions=*/false);
}

// The file under `out` that an id of the export names.
fs::path Local(const fs::path& out, const std::string& id) {
  EXPECT_TRUE(id.starts_with(kBase + "/")) << id;
  return out / id.substr(kBase.size() + 1);
}

bool IsLanguageMap(const json& j) {
  if (!j.is_object() || j.empty()) return false;
  for (const auto& [language, values] : j.items()) {
    if (!values.is_array() || values.empty()) return false;
    for (const json& v : values)
      if (!v.is_string()) return false;
  }
  return true;
}

// PSNR of 8-bit pictures of one size.
double Psnr(const Image<uint8_t>& a, const Image<uint8_t>& b) {
  double sse = 0;
  size_t n = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x)
      for (int c = 0; c < a.channels(); ++c, ++n) sse += std::pow(a(x, y, c) - b(x, y, c), 2);
  return sse > 0 ? 10 * std::log10(255.0 * 255.0 * double(n) / sse) : 99;
}

// The canonical colour's region [x, x + w) x [y, y + h), each s x s block averaged (linear),
// sRGB-encoded: what a IIIF tile of scale factor s shows.
Image<uint8_t> ExpectedTile(const Image<float>& colour, int x, int y, int w, int h, int s) {
  const int tw = (w + s - 1) / s, th = (h + s - 1) / s;
  Image<uint8_t> out(tw, th, 3, uint8_t(0));
  for (int ty = 0; ty < th; ++ty)
    for (int tx = 0; tx < tw; ++tx)
      for (int c = 0; c < 3; ++c) {
        double sum = 0;
        int n = 0;
        for (int dy = 0; dy < s && ty * s + dy < h; ++dy)
          for (int dx = 0; dx < s && tx * s + dx < w; ++dx, ++n)
            sum += std::clamp(double(colour(x + tx * s + dx, y + ty * s + dy, c)), 0.0, 1.0);
        out(tx, ty, c) = uint8_t(std::lround(255 * SrgbEncode(sum / n)));
      }
  return out;
}

class WebExportTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    copy_ = SmallCopy();
    ASSERT_TRUE(copy_);
    dir_ = std::make_unique<toile::testing::TempDir>("web_export");
    options_.base_url = kBase + "/";  // a trailing slash is dropped
    options_.iiif_tile = 128;
    options_.deepzoom_tile = 64;
    auto report = ExportWeb(*copy_, dir_->path(), options_);
    ASSERT_TRUE(report) << report.error().message();
    report_ = *report;
  }
  static void TearDownTestSuite() { dir_.reset(); }

  static inline std::shared_ptr<const DigitalCopy> copy_;
  static inline std::unique_ptr<toile::testing::TempDir> dir_;
  static inline WebExportOptions options_;
  static inline WebExportReport report_;
};

TEST_F(WebExportTest, IiifInfoHasTheRequiredFieldsAndEveryTileShowsItsRegion) {
  const fs::path out = dir_->path();
  const json info = ReadJson(out / "iiif/colour/info.json");
  ASSERT_TRUE(info.is_object());
  EXPECT_EQ(info.value("@context", ""), "http://iiif.io/api/image/3/context.json");
  EXPECT_EQ(info.value("id", ""), kBase + "/iiif/colour");
  EXPECT_EQ(info.value("type", ""), "ImageService3");
  EXPECT_EQ(info.value("protocol", ""), "http://iiif.io/api/image");
  EXPECT_EQ(info.value("profile", ""), "level0");
  ASSERT_TRUE(info["width"].is_number_integer() && info["height"].is_number_integer());
  const int W = info["width"], H = info["height"];
  EXPECT_EQ(W, copy_->manifest.width);
  EXPECT_EQ(H, copy_->manifest.height);
  ASSERT_TRUE(info["tiles"].is_array() && info["tiles"].size() == 1);
  const json& tiles = info["tiles"][0];
  ASSERT_TRUE(tiles["width"].is_number_integer() && tiles["scaleFactors"].is_array());
  const int T = tiles["width"];
  const Image<float> colour = CanonicalColour(*copy_, options_.light);
  int checked = 0;
  int previous = 0;
  for (const json& sf : tiles["scaleFactors"]) {
    ASSERT_TRUE(sf.is_number_integer());
    const int s = sf;
    EXPECT_EQ(s, previous ? 2 * previous : 1);
    previous = s;
    // The URLs a level-0 client asks for, as the specification's canonical form has them.
    for (int y = 0; y < H; y += T * s)
      for (int x = 0; x < W; x += T * s) {
        const int w = std::min(T * s, W - x), h = std::min(T * s, H - y);
        const std::string region =
            x == 0 && y == 0 && w == W && h == H ? "full" : fmt::format("{},{},{},{}", x, y, w, h);
        const fs::path file = out / "iiif/colour" / region /
                              fmt::format("{},{}", (w + s - 1) / s, (h + s - 1) / s) / "0" /
                              "default.jpg";
        auto tile = ReadImageAs<uint8_t>(file);
        ASSERT_TRUE(tile) << tile.error().message();
        const Image<uint8_t> expected = ExpectedTile(colour, x, y, w, h, s);
        ASSERT_EQ(tile->width(), expected.width()) << file;
        ASSERT_EQ(tile->height(), expected.height()) << file;
        EXPECT_GE(Psnr(*tile, expected), 35) << file;
        ++checked;
      }
  }
  EXPECT_GE(previous, 2);  // more than one level at these tiles
  EXPECT_GT(checked, 4);
  ASSERT_TRUE(info["sizes"].is_array() && !info["sizes"].empty());
  for (const json& size : info["sizes"]) {
    ASSERT_TRUE(size["width"].is_number_integer() && size["height"].is_number_integer());
    EXPECT_TRUE(fs::exists(out / "iiif/colour/full" /
                           fmt::format("{},{}", int(size["width"]), int(size["height"])) / "0" /
                           "default.jpg"))
        << size;
  }
}

TEST_F(WebExportTest, ManifestHasTheRequiredFieldsAndPointsAtFilesThatExist) {
  const fs::path out = dir_->path();
  const json m = ReadJson(out / "manifest.json");
  ASSERT_TRUE(m.is_object());
  EXPECT_EQ(m.value("@context", ""), "http://iiif.io/api/presentation/3/context.json");
  EXPECT_EQ(m.value("id", ""), kBase + "/manifest.json");
  EXPECT_EQ(m.value("type", ""), "Manifest");
  EXPECT_TRUE(IsLanguageMap(m["label"]));
  ASSERT_TRUE(m["items"].is_array() && m["items"].size() == 1);
  const json& canvas = m["items"][0];
  EXPECT_EQ(canvas.value("type", ""), "Canvas");
  ASSERT_TRUE(canvas["id"].is_string());
  EXPECT_EQ(canvas.value("width", 0), copy_->manifest.width);
  EXPECT_EQ(canvas.value("height", 0), copy_->manifest.height);
  ASSERT_TRUE(canvas["items"].is_array() && canvas["items"].size() == 1);
  const json& page = canvas["items"][0];
  EXPECT_EQ(page.value("type", ""), "AnnotationPage");
  EXPECT_TRUE(page["id"].is_string());
  ASSERT_TRUE(page["items"].is_array() && page["items"].size() == 1);
  const json& annotation = page["items"][0];
  EXPECT_EQ(annotation.value("type", ""), "Annotation");
  EXPECT_EQ(annotation.value("motivation", ""), "painting");
  EXPECT_EQ(annotation.value("target", ""), canvas["id"]);
  EXPECT_TRUE(annotation["id"].is_string());
  const json& body = annotation["body"];
  EXPECT_EQ(body.value("type", ""), "Image");
  EXPECT_EQ(body.value("format", ""), "image/jpeg");
  EXPECT_TRUE(fs::is_regular_file(Local(out, body.value("id", ""))));
  ASSERT_TRUE(body["service"].is_array() && !body["service"].empty());
  EXPECT_EQ(body["service"][0].value("id", ""), kBase + "/iiif/colour");
  EXPECT_EQ(body["service"][0].value("type", ""), "ImageService3");
  ASSERT_TRUE(m["seeAlso"].is_array() && !m["seeAlso"].empty());
  for (const json& also : m["seeAlso"]) {
    EXPECT_TRUE(also["type"].is_string() && IsLanguageMap(also["label"]));
    EXPECT_TRUE(fs::is_regular_file(Local(out, also.value("id", ""))));
  }
  const json report = ReadJson(out / "export.json");
  EXPECT_EQ(report.value("kind", ""), "toile-web-export");
  EXPECT_EQ(report.value("iiif_files", 0), report_.iiif_files);
}

// A Deep Zoom level read back from its tiles, each overlap checked against the tiles beside it.
Image<uint8_t> Reassemble(const fs::path& files, int level, int w, int h, int tile, int overlap,
                          int channels) {
  Image<uint8_t> out(w, h, channels, uint8_t(0));
  for (int r = 0; r * tile < h; ++r)
    for (int c = 0; c * tile < w; ++c) {
      const fs::path file = files / std::to_string(level) / fmt::format("{}_{}.png", c, r);
      auto t = ReadImageAs<uint8_t>(file);
      EXPECT_TRUE(t) << file;
      if (!t) continue;
      const int x0 = std::max(0, c * tile - overlap), y0 = std::max(0, r * tile - overlap);
      EXPECT_EQ(t->width(), std::min(w, (c + 1) * tile + overlap) - x0) << file;
      EXPECT_EQ(t->height(), std::min(h, (r + 1) * tile + overlap) - y0) << file;
      EXPECT_EQ(t->channels(), channels) << file;
      for (int y = 0; y < t->height(); ++y)
        for (int x = 0; x < t->width(); ++x)
          for (int k = 0; k < channels; ++k) {
            const bool mine = x0 + x >= c * tile && y0 + y >= r * tile;
            if (mine)
              out(x0 + x, y0 + y, k) = (*t)(x, y, k);
            else if ((*t)(x, y, k) != out(x0 + x, y0 + y, k))
              ADD_FAILURE() << file << ": the overlap differs at " << x << ", " << y;
          }
    }
  return out;
}

TEST_F(WebExportTest, OpenLimeLayerNamesItsPyramidsAndEveryLevelHoldsTheMapsPixels) {
  const fs::path lime = dir_->path() / "openlime";
  const json layer = ReadJson(lime / "brdf.json");
  EXPECT_EQ(layer.value("type", ""), "brdf");
  EXPECT_EQ(layer.value("layout", ""), "deepzoom");
  ASSERT_TRUE(layer["alphaLimits"].is_array() && layer["alphaLimits"].size() == 2);
  EXPECT_LT(layer["alphaLimits"][0].get<double>(), layer["alphaLimits"][1].get<double>());
  const DigitalCopy& copy = *copy_;
  const int W = copy.manifest.width, H = copy.manifest.height;
  for (const char* channel : {"kd", "ks", "normals", "gloss"}) {
    SCOPED_TRACE(channel);
    const std::string dzi = layer["channels"].value(channel, "");
    ASSERT_FALSE(dzi.empty());
    std::ifstream in(lime / dzi);
    ASSERT_TRUE(in) << dzi;
    const std::string xml((std::istreambuf_iterator<char>(in)), {});
    std::smatch m;
    ASSERT_TRUE(std::regex_search(xml, m, std::regex("Overlap=\"(\\d+)\" TileSize=\"(\\d+)\"")));
    const int overlap = std::stoi(m[1]), tile = std::stoi(m[2]);
    ASSERT_TRUE(std::regex_search(xml, m, std::regex("Width=\"(\\d+)\" Height=\"(\\d+)\"")));
    ASSERT_EQ(std::stoi(m[1]), W);
    ASSERT_EQ(std::stoi(m[2]), H);
    const bool srgb = std::string(channel) == "kd" || std::string(channel) == "ks";
    const int channels = std::string(channel) == "gloss" ? 1 : 3;
    const fs::path files = lime / (dzi.substr(0, dzi.size() - 4) + "_files");
    const int top = int(std::ceil(std::log2(double(std::max(W, H)))));
    Image<uint8_t> above;
    for (int level = top; level >= 0; --level) {
      const int s = 1 << (top - level);
      const int w = (W + s - 1) / s, h = (H + s - 1) / s;
      Image<uint8_t> picture = Reassemble(files, level, w, h, tile, overlap, channels);
      if (level == top && std::string(channel) == "kd") {
        for (int j = 0; j < H; ++j)
          for (int i = 0; i < W; ++i)
            for (int c = 0; c < 3; ++c)
              ASSERT_EQ(
                  picture(i, H - 1 - j, c),
                  std::lround(255 * SrgbEncode(std::clamp(kPi * copy.rho_d(i, j, c), 0.0, 1.0))));
      }
      if (level == top && std::string(channel) == "normals") {
        for (int j = 0; j < H; ++j)
          for (int i = 0; i < W; ++i)
            ASSERT_NEAR(picture(i, H - 1 - j, 0), 127.5 * (1 + copy.geometry(i, j, 1)), 0.51);
      }
      if (level < top) {  // the 2 x 2 mean of the level above, in linear values
        auto linear = [&](uint8_t v) { return srgb ? SrgbDecode(v / 255.0) : v / 255.0; };
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x)
            for (int k = 0; k < channels; ++k) {
              double sum = 0;
              int n = 0;
              for (int dy = 0; dy < 2 && 2 * y + dy < above.height(); ++dy)
                for (int dx = 0; dx < 2 && 2 * x + dx < above.width(); ++dx, ++n)
                  sum += linear(above(2 * x + dx, 2 * y + dy, k));
              const double mean = sum / n;
              ASSERT_NEAR(linear(picture(x, y, k)), mean, srgb ? 0.02 : 2.5 / 255)
                  << "level " << level << " at " << x << ", " << y;
            }
      }
      above = std::move(picture);
    }
  }
}

TEST(WebExport, TheWardLobeHasTheLafortuneLobesPeakAndFallOffAlongTheNormal) {
  for (double k : {5.0, 20.0, 100.0, 400.0}) {
    const WardLobe ward = WardOfLafortune(k);
    auto ward_at = [&](double theta) {  // seen along the normal, lit from theta
      const double half = theta / 2;
      return ward.scale * std::exp(-std::pow(std::tan(half) / ward.alpha, 2)) /
             (4 * kPi * ward.alpha * ward.alpha * std::sqrt(std::cos(theta)));
    };
    EXPECT_NEAR(ward_at(0), 1.0, 1e-12) << k;                   // rho_s's peak
    const double half_width = std::acos(std::pow(0.5, 1 / k));  // cos^k = 1/2
    EXPECT_NEAR(ward_at(half_width), 0.5, 0.05) << k;
  }
}

TEST(WebExport, AWhiteLambertianCanvasIsWhiteUnderTheCanonicalLight) {
  const int w = 40, h = 30;
  Image<float> height(w, h, 1, 0.f), normal(w, h, 3, 0.f), rho_d(w, h, 3, float(1 / kPi)),
      rho_s(w, h, 3, 0.f), lobe(w, h, 4, 0.f);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      normal(i, j, 2) = 1;
      lobe(i, j, 0) = lobe(i, j, 1) = -1;
      lobe(i, j, 2) = 1;
      lobe(i, j, 3) = 10;
    }
  processing::CopySources sources;
  sources.height = height.view();
  sources.normal = normal.view();
  sources.rho_d = rho_d.view();
  sources.rho_s = rho_s.view();
  sources.lobe = lobe.view();
  sources.pitch_mm = 0.1;
  auto copy = processing::AssembleCopy(sources);
  ASSERT_TRUE(copy) << copy.error().message();
  for (const Light light : {Light{135, 45}, Light{0, 20}, Light{270, 90}}) {
    const Image<float> colour = CanonicalColour(*copy, light);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c) ASSERT_NEAR(colour(x, y, c), 1.0, 2e-3);
  }
}

TEST(WebExport, BadOptionsAndAnUnwritablePlaceAreRefusedByName) {
  auto copy = SmallCopy();
  ASSERT_TRUE(copy);
  toile::testing::TempDir dir;
  WebExportOptions o;
  o.base_url = "ftp://museum.example/x";
  auto refused = ExportWeb(*copy, dir.path(), o);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message().find("base_url"), std::string::npos);
  o = {};
  o.iiif_tile = 10;
  refused = ExportWeb(*copy, dir.path(), o);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message().find("iiif_tile"), std::string::npos);
  o = {};
  o.label = "caf\xe9 \xff";  // Latin-1, not UTF-8: replaced in the manifest, nothing thrown
  auto latin = ExportWeb(*copy, dir / "latin", o);
  ASSERT_TRUE(latin) << latin.error().message();
  EXPECT_TRUE(ReadJson(dir / "latin" / "manifest.json")["label"]["en"][0].is_string());
  std::ofstream(dir / "a-file") << "not a directory";
  refused = ExportWeb(*copy, dir / "a-file" / "export", WebExportOptions{});
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message().find("a-file"), std::string::npos)
      << refused.error().message();
}

}  // namespace
}  // namespace toile::render
