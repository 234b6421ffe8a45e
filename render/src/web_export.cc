#include "toile/render/web_export.h"

#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <vector>
// jpeglib.h needs FILE and size_t declared first.
#include <jpeglib.h>

#include "shading.h"
#include "toile/core/colorimetry.h"
#include "toile/core/files.h"
#include "toile/core/image_io.h"
#include "toile/core/log.h"
#include "toile/core/validate.h"

namespace toile::render {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr double kPi = 3.14159265358979323846;
// The α OpenLIME's Ward lobe is given at most and at least (its defaults are 0.01 and 0.5).
constexpr double kAlphaFloor = 0.01, kAlphaCeiling = 1.0;

// Row j of the copy (rows run up the painting) is row height - 1 - j of a picture.
int PictureRow(const DigitalCopy& copy, int j) { return copy.manifest.height - 1 - j; }

// One level smaller: each pixel the mean of the (up to) 2 x 2 pixels it covers.
Image<float> Halve(const Image<float>& in) {
  const int w = (in.width() + 1) / 2, h = (in.height() + 1) / 2, c = in.channels();
  Image<float> out(w, h, c, 0.f);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < c; ++k) {
        float sum = 0;
        int n = 0;
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx) {
            const int sx = 2 * x + dx, sy = 2 * y + dy;
            if (sx >= in.width() || sy >= in.height()) continue;
            sum += in(sx, sy, k);
            ++n;
          }
        out(x, y, k) = sum / float(n);
      }
  });
  return out;
}

// Level 0 the image itself, each next one halved, down to `smallest` pixels on the longer side.
std::vector<Image<float>> Pyramid(Image<float> full, int smallest) {
  std::vector<Image<float>> levels;
  levels.push_back(std::move(full));
  while (std::max(levels.back().width(), levels.back().height()) > smallest)
    levels.push_back(Halve(levels.back()));
  return levels;
}

enum class Encoding { kSrgb, kLinear };

// The pixels [x0, x1) x [y0, y1) of `level` as 8 bits.
Image<uint8_t> Crop8(const Image<float>& level, int x0, int y0, int x1, int y1, Encoding e) {
  Image<uint8_t> out(x1 - x0, y1 - y0, level.channels(), uint8_t(0));
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x)
      for (int k = 0; k < level.channels(); ++k) {
        const double v = std::clamp(double(level(x, y, k)), 0.0, 1.0);
        out(x - x0, y - y0, k) =
            uint8_t(std::lround(255 * (e == Encoding::kSrgb ? SrgbEncode(v) : v)));
      }
  return out;
}

// libjpeg's errors end the encoding here instead of ending the process.
struct JpegError {
  jpeg_error_mgr manager;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

void OnJpegError(j_common_ptr info) {
  auto* e = reinterpret_cast<JpegError*>(info->err);
  (*info->err->format_message)(info, e->message);
  std::longjmp(e->jump, 1);
}

// RGB as baseline JPEG with full chroma (4:4:4). On the small test painting's tiles, against
// their exact pixels: halved chroma (OpenCV's) 28.6-34.5 dB at quality 90 and no better at 98;
// full chroma 33.2-42 dB at 90, 37.7-45.5 dB at 95.
Status WriteJpeg(const fs::path& path, const Image<uint8_t>& image, int quality) {
  jpeg_compress_struct info{};
  JpegError error{};
  info.err = jpeg_std_error(&error.manager);
  error.manager.error_exit = OnJpegError;
  unsigned char* buffer = nullptr;
  unsigned long size = 0;
  if (setjmp(error.jump)) {
    jpeg_destroy_compress(&info);
    std::free(buffer);
    return MakeError(ErrorCode::kIo, "encoding '{}' as JPEG: {}", path.string(), error.message);
  }
  jpeg_create_compress(&info);
  jpeg_mem_dest(&info, &buffer, &size);
  info.image_width = JDIMENSION(image.width());
  info.image_height = JDIMENSION(image.height());
  info.input_components = 3;
  info.in_color_space = JCS_RGB;
  jpeg_set_defaults(&info);
  jpeg_set_quality(&info, quality, TRUE);
  for (int c = 0; c < 3; ++c) info.comp_info[c].h_samp_factor = info.comp_info[c].v_samp_factor = 1;
  info.optimize_coding = TRUE;
  jpeg_start_compress(&info, TRUE);
  while (info.next_scanline < info.image_height) {
    JSAMPROW row =
        const_cast<uint8_t*>(image.data()) + size_t(info.next_scanline) * 3 * image.width();
    jpeg_write_scanlines(&info, &row, 1);
  }
  jpeg_finish_compress(&info);
  jpeg_destroy_compress(&info);
  const std::vector<uint8_t> bytes(buffer, buffer + size);
  std::free(buffer);
  return WriteFileAtomic(path, bytes, Durability::kNone);
}

// A file of the export: a crop of one pyramid level.
struct Tile {
  fs::path path;
  const Image<float>* level = nullptr;
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  Encoding encoding = Encoding::kSrgb;
  bool jpeg = false;
};

// Writes every tile, several at once; the directories are made first.
Status WriteTiles(const std::vector<Tile>& tiles, int jpeg_quality) {
  std::vector<fs::path> directories;
  for (const Tile& t : tiles) directories.push_back(t.path.parent_path());
  std::sort(directories.begin(), directories.end());
  directories.erase(std::unique(directories.begin(), directories.end()), directories.end());
  for (const fs::path& d : directories) TOILE_RETURN_IF_ERROR(CreateDirectories(d));
  std::vector<Status> status(tiles.size());
  tbb::parallel_for(size_t(0), tiles.size(), [&](size_t n) {
    const Tile& t = tiles[n];
    const Image<uint8_t> pixels = Crop8(*t.level, t.x0, t.y0, t.x1, t.y1, t.encoding);
    status[n] = t.jpeg ? WriteJpeg(t.path, pixels, jpeg_quality)
                       : WriteImage(t.path, pixels.view(), Durability::kNone);
  });
  for (Status& s : status) TOILE_RETURN_IF_ERROR(std::move(s));
  return {};
}

// IIIF Image API 3.0, level 0: info.json and, at each scale factor, the tiles at their canonical
// URLs ({region}/{size}/0/default.jpg), with the whole image at each size that info.json lists.
json IiifTiles(const std::vector<Image<float>>& levels, const WebExportOptions& o,
               const fs::path& dir, const std::string& id, std::vector<Tile>& tiles) {
  const int W = levels[0].width(), H = levels[0].height(), T = o.iiif_tile;
  std::vector<std::string> seen;
  auto add = [&](size_t level, int x, int y, int w, int h) {
    const int s = 1 << level;
    const std::string region =
        x == 0 && y == 0 && w == W && h == H ? "full" : fmt::format("{},{},{},{}", x, y, w, h);
    const int sw = (w + s - 1) / s, sh = (h + s - 1) / s;
    const std::string url = fmt::format("{}/{},{}/0/default.jpg", region, sw, sh);
    if (std::find(seen.begin(), seen.end(), url) != seen.end()) return;
    seen.push_back(url);
    tiles.push_back(
        {dir / url, &levels[level], x / s, y / s, x / s + sw, y / s + sh, Encoding::kSrgb, true});
  };
  json scale_factors = json::array(), sizes = json::array();
  size_t coarsest = 0;  // the first level in one tile
  for (size_t l = 0; l < levels.size(); ++l) {
    const int s = 1 << l;
    scale_factors.push_back(s);
    for (int y = 0; y < H; y += T * s)
      for (int x = 0; x < W; x += T * s)
        add(l, x, y, std::min(T * s, W - x), std::min(T * s, H - y));
    coarsest = l;
    if (std::max(levels[l].width(), levels[l].height()) <= T) break;
  }
  for (size_t l = coarsest + 1; l-- > 0;) {
    if (l != coarsest && std::max(levels[l].width(), levels[l].height()) > o.max_whole_size)
      continue;
    add(l, 0, 0, W, H);
    sizes.push_back({{"width", levels[l].width()}, {"height", levels[l].height()}});
  }
  return {{"@context", "http://iiif.io/api/image/3/context.json"},
          {"id", id},
          {"type", "ImageService3"},
          {"protocol", "http://iiif.io/api/image"},
          {"profile", "level0"},
          {"width", W},
          {"height", H},
          {"sizes", sizes},
          {"tiles", json::array({{{"width", T}, {"height", T}, {"scaleFactors", scale_factors}}})}};
}

// A Deep Zoom pyramid (name.dzi and name_files/LEVEL/COLUMN_ROW.png): level `top` is the image,
// each one below it halved, level 0 a single pixel.
std::string DeepZoom(const std::vector<Image<float>>& levels, int tile, Encoding encoding,
                     const fs::path& dir, const std::string& name, std::vector<Tile>& tiles) {
  const int top = int(levels.size()) - 1, overlap = 1;
  for (int p = 0; p <= top; ++p) {
    const Image<float>& level = levels[size_t(p)];
    const int w = level.width(), h = level.height();
    for (int r = 0; r * tile < h; ++r)
      for (int c = 0; c * tile < w; ++c)
        tiles.push_back({dir / fmt::format("{}_files/{}/{}_{}.png", name, top - p, c, r), &level,
                         std::max(0, c * tile - overlap), std::max(0, r * tile - overlap),
                         std::min(w, (c + 1) * tile + overlap),
                         std::min(h, (r + 1) * tile + overlap), encoding, false});
  }
  return fmt::format(
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<Image xmlns=\"http://schemas.microsoft.com/deepzoom/2008\" Format=\"png\" "
      "Overlap=\"{}\" TileSize=\"{}\">\n  <Size Width=\"{}\" Height=\"{}\"/>\n</Image>\n",
      overlap, tile, levels[0].width(), levels[0].height());
}

// The BRDF layer's four maps as pictures (row 0 at the top), and what their conversion clipped.
struct BrdfMaps {
  Image<float> kd, ks, normals, gloss;
  std::array<double, 2> alpha_limits{kAlphaFloor, kAlphaCeiling};
  double ks_clipped = 0, alpha_clamped = 0;
};

BrdfMaps OpenLimeMaps(const DigitalCopy& copy) {
  const int w = copy.manifest.width, h = copy.manifest.height;
  BrdfMaps m{Image<float>(w, h, 3, 0.f), Image<float>(w, h, 3, 0.f), Image<float>(w, h, 3, 0.f),
             Image<float>(w, h, 1, 0.f)};
  // α over the glossy texels sets the layer's limits, within what OpenLIME's Ward can take.
  double lo = kAlphaCeiling, hi = kAlphaFloor;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i)
      if (copy.rho_s(i, j, 0) + copy.rho_s(i, j, 1) + copy.rho_s(i, j, 2) > 0) {
        const double a = WardOfLafortune(copy.lobe(i, j, 3)).alpha;
        lo = std::min(lo, a);
        hi = std::max(hi, a);
      }
  lo = std::clamp(lo, kAlphaFloor, kAlphaCeiling);
  hi = std::clamp(hi, kAlphaFloor, kAlphaCeiling);
  if (hi <= lo) hi = std::min(kAlphaCeiling, 2 * lo);
  m.alpha_limits = {lo, hi};
  const double r0 = std::pow(lo, 0.25), r1 = std::pow(hi, 0.25);
  size_t ks_clipped = 0, clamped = 0, glossy = 0;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const int y = PictureRow(copy, j);
      const WardLobe ward = WardOfLafortune(copy.lobe(i, j, 3));
      bool clipped = false, shiny = false;
      for (int c = 0; c < 3; ++c) {
        m.kd(i, y, c) = float(std::clamp(kPi * copy.rho_d(i, j, c), 0.0, 1.0));
        const double ks = copy.rho_s(i, j, c) * ward.scale;
        clipped |= ks > 1;
        shiny |= ks > 0;
        m.ks(i, y, c) = float(std::min(ks, 1.0));  // what an 8-bit map holds
      }
      const float nx = copy.geometry(i, j, 1), ny = copy.geometry(i, j, 2);
      const float nz = std::sqrt(std::max(0.f, 1 - nx * nx - ny * ny));
      m.normals(i, y, 0) = 0.5f * (nx + 1);
      m.normals(i, y, 1) = 0.5f * (ny + 1);
      m.normals(i, y, 2) = 0.5f * (nz + 1);
      ks_clipped += clipped;
      if (!shiny) continue;
      ++glossy;
      clamped += ward.alpha < lo || ward.alpha > hi;
      const double g = (r1 - std::pow(std::clamp(ward.alpha, lo, hi), 0.25)) / (r1 - r0);
      m.gloss(i, y, 0) = float(g);
    }
  m.ks_clipped = double(ks_clipped) / double(copy.Texels());
  m.alpha_clamped = glossy ? double(clamped) / double(glossy) : 0.0;
  return m;
}

json OpenLimeLayer(const BrdfMaps& maps, const DigitalCopy& copy) {
  return {
      {"type", "brdf"},
      {"layout", "deepzoom"},
      {"channels",
       {{"kd", "kd.dzi"}, {"ks", "ks.dzi"}, {"normals", "normals.dzi"}, {"gloss", "gloss.dzi"}}},
      {"colorspaces", {{"kd", "srgb"}, {"ks", "srgb"}}},
      {"alphaLimits", maps.alpha_limits},
      {"width", copy.manifest.width},
      {"height", copy.manifest.height},
      {"pitch_mm", copy.manifest.pitch_mm},
      {"conversion",
       "kd = pi rho_d; ks = rho_s 4 pi alpha^2 and alpha = 1 / sqrt(2 k): OpenLIME's isotropic "
       "Ward lobe with the Lafortune lobe's peak and fall-off seen along the normal; gloss g "
       "gives alpha = (a1^(1/4) - g (a1^(1/4) - a0^(1/4)))^4 for alphaLimits [a0, a1]; "
       "normals (n + 1) / 2, x right and y up the painting"}};
}

json Manifest(const DigitalCopy& copy, const WebExportOptions& o, const std::string& base,
              const json& info) {
  const std::string label = o.label.empty()
                                ? fmt::format("Toile digital copy, {:.1f} x {:.1f} mm",
                                              copy.manifest.WidthMm(), copy.manifest.HeightMm())
                                : o.label;
  const json& largest = info["sizes"].back();
  const std::string canvas = base + "/canvas/1", service = info["id"];
  const json body = {
      {"id", fmt::format("{}/full/{},{}/0/default.jpg", service, int(largest["width"]),
                         int(largest["height"]))},
      {"type", "Image"},
      {"format", "image/jpeg"},
      {"width", largest["width"]},
      {"height", largest["height"]},
      {"service",
       json::array({{{"id", service}, {"type", "ImageService3"}, {"profile", "level0"}}})}};
  auto text = [](const std::string& s) { return json{{"en", json::array({s})}}; };
  return {
      {"@context", "http://iiif.io/api/presentation/3/context.json"},
      {"id", base + "/manifest.json"},
      {"type", "Manifest"},
      {"label", text(label)},
      {"summary", text(fmt::format("The colour under a light from azimuth {:g}°, elevation {:g}°; "
                                   "the relightable reflectance is the OpenLIME layer in seeAlso.",
                                   o.light.azimuth_deg, o.light.elevation_deg))},
      {"metadata",
       json::array({{{"label", text("Size")},
                     {"value", text(fmt::format("{:.2f} x {:.2f} mm", copy.manifest.WidthMm(),
                                                copy.manifest.HeightMm()))}},
                    {{"label", text("Pitch")},
                     {"value", text(fmt::format("{:g} mm a pixel", copy.manifest.pitch_mm))}}})},
      {"items",
       json::array(
           {{{"id", canvas},
             {"type", "Canvas"},
             {"label", text(label)},
             {"width", info["width"]},
             {"height", info["height"]},
             {"items", json::array({{{"id", canvas + "/page/1"},
                                     {"type", "AnnotationPage"},
                                     {"items", json::array({{{"id", canvas + "/page/1/colour"},
                                                             {"type", "Annotation"},
                                                             {"motivation", "painting"},
                                                             {"body", body},
                                                             {"target", canvas}}})}}})}}})},
      {"seeAlso", json::array({{{"id", base + "/openlime/brdf.json"},
                                {"type", "Dataset"},
                                {"format", "application/json"},
                                {"label", text("OpenLIME BRDF layer: the relightable copy")}}})}};
}

// A document as its file holds it: text that is not UTF-8 (a label given on the command line)
// replaced, not thrown.
std::string Text(const json& doc) {
  return doc.dump(2, ' ', false, json::error_handler_t::replace) + "\n";
}

uint64_t BytesOf(const std::vector<Tile>& tiles) {
  uint64_t bytes = 0;
  for (const Tile& t : tiles) {
    std::error_code ec;
    bytes += fs::file_size(t.path, ec);
  }
  return bytes;
}

}  // namespace

Status WebExportOptions::Validate() const {
  const bool http = base_url.starts_with("http://") || base_url.starts_with("https://");
  const bool plain = base_url.find_first_of(" \"<>\\") == std::string::npos;
  return Check()
      .That(http && plain && base_url.size() > 8, "base_url",
            "must be an absolute http:// or https:// URL without spaces or quotes")
      .InRange("iiif_tile", iiif_tile, 64, 4096)
      .InRange("deepzoom_tile", deepzoom_tile, 64, 4096)
      .InRange("jpeg_quality", jpeg_quality, 50, 100)
      .InRange("max_whole_size", max_whole_size, 1, 65536)
      .That(light.elevation_deg > 0 && light.elevation_deg <= 90, "light",
            "the elevation must be in (0, 90] degrees")
      .Done();
}

WardLobe WardOfLafortune(double k) {
  // cos^k θ ≈ exp(-k θ² / 2) and Ward's exp(-tan²(θ/2) / α²) ≈ exp(-θ² / (4 α²)); the peaks
  // rho_s and ks / (4 π α²).
  const double alpha = 1 / std::sqrt(2 * std::max(k, 1e-6));
  return {alpha, 4 * kPi * alpha * alpha};
}

Image<float> CanonicalColour(const DigitalCopy& copy, const Light& light) {
  const int w = copy.manifest.width, h = copy.manifest.height;
  const detail::Textures textures(copy);
  const Eigen::Vector3f l = light.Direction().cast<float>();
  const float pitch = float(copy.manifest.pitch_mm);
  Image<float> out(w, h, 3, 0.f);
  tbb::parallel_for(0, h, [&](int j) {
    for (int i = 0; i < w; ++i) {
      const Eigen::Vector3f p(float(i) * pitch, float(j) * pitch, copy.geometry(i, j, 0));
      const Eigen::Vector3f eye = p + Eigen::Vector3f(0, 0, 1e6f);
      const Eigen::Vector3f c = detail::Shade(textures, p, eye, l) / l.z();
      for (int k = 0; k < 3; ++k) out(i, PictureRow(copy, j), k) = c[k];
    }
  });
  return out;
}

Result<WebExportReport> ExportWeb(const DigitalCopy& copy, const fs::path& out,
                                  const WebExportOptions& options) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  TOILE_RETURN_IF_ERROR(processing::ValidateCopy(copy));
  const auto t0 = std::chrono::steady_clock::now();
  const auto log = Logger("render.web_export");
  std::string base = options.base_url;
  while (base.ends_with('/')) base.pop_back();

  WebExportReport report;
  report.width = copy.manifest.width;
  report.height = copy.manifest.height;
  std::vector<Tile> iiif, deepzoom;

  Image<float> colour = CanonicalColour(copy, options.light);
  size_t clipped = 0;
  for (int y = 0; y < colour.height(); ++y)
    for (int x = 0; x < colour.width(); ++x) {
      clipped += colour(x, y, 0) > 1 || colour(x, y, 1) > 1 || colour(x, y, 2) > 1;
      for (int c = 0; c < 3; ++c)  // the pyramid averages what is shown
        colour(x, y, c) = std::clamp(colour(x, y, c), 0.f, 1.f);
    }
  report.colour_clipped = double(clipped) / double(copy.Texels());
  const std::vector<Image<float>> colour_levels = Pyramid(std::move(colour), 1);
  const fs::path iiif_dir = out / "iiif" / "colour";
  const json info = IiifTiles(colour_levels, options, iiif_dir, base + "/iiif/colour", iiif);
  log->info("IIIF: {} files at {} scale factors", iiif.size(),
            info["tiles"][0]["scaleFactors"].size());

  BrdfMaps maps = OpenLimeMaps(copy);
  report.ks_clipped = maps.ks_clipped;
  report.alpha_clamped = maps.alpha_clamped;
  report.alpha_limits = maps.alpha_limits;
  const fs::path lime = out / "openlime";
  std::vector<std::vector<Image<float>>> pyramids;
  std::vector<std::pair<std::string, std::string>> dzi;
  const std::pair<const char*, Encoding> names[] = {{"kd", Encoding::kSrgb},
                                                    {"ks", Encoding::kSrgb},
                                                    {"normals", Encoding::kLinear},
                                                    {"gloss", Encoding::kLinear}};
  Image<float>* sources[] = {&maps.kd, &maps.ks, &maps.normals, &maps.gloss};
  pyramids.reserve(4);
  for (int n = 0; n < 4; ++n) pyramids.push_back(Pyramid(std::move(*sources[n]), 1));
  for (int n = 0; n < 4; ++n)
    dzi.emplace_back(names[n].first, DeepZoom(pyramids[size_t(n)], options.deepzoom_tile,
                                              names[n].second, lime, names[n].first, deepzoom));
  log->info("OpenLIME: {} Deep Zoom tiles in 4 pyramids of {} levels", deepzoom.size(),
            pyramids[0].size());

  TOILE_RETURN_IF_ERROR(WriteTiles(iiif, options.jpeg_quality));
  TOILE_RETURN_IF_ERROR(WriteTiles(deepzoom, options.jpeg_quality));
  for (const auto& [name, xml] : dzi)
    TOILE_RETURN_IF_ERROR(WriteFileAtomic(lime / (name + ".dzi"), xml, Durability::kNone));
  TOILE_RETURN_IF_ERROR(WriteFileAtomic(iiif_dir / "info.json", Text(info), Durability::kNone));
  TOILE_RETURN_IF_ERROR(
      WriteFileAtomic(lime / "brdf.json", Text(OpenLimeLayer(maps, copy)), Durability::kNone));
  TOILE_RETURN_IF_ERROR(WriteFileAtomic(
      out / "manifest.json", Text(Manifest(copy, options, base, info)), Durability::kNone));

  report.iiif_files = int(iiif.size());
  report.deepzoom_files = int(deepzoom.size());
  report.bytes = BytesOf(iiif) + BytesOf(deepzoom);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const json doc = {{"kind", "toile-web-export"},
                    {"version", 1},
                    {"width", report.width},
                    {"height", report.height},
                    {"pitch_mm", copy.manifest.pitch_mm},
                    {"light",
                     {{"azimuth_deg", options.light.azimuth_deg},
                      {"elevation_deg", options.light.elevation_deg}}},
                    {"manifest", "manifest.json"},
                    {"iiif", "iiif/colour/info.json"},
                    {"openlime", "openlime/brdf.json"},
                    {"iiif_files", report.iiif_files},
                    {"deepzoom_files", report.deepzoom_files},
                    {"bytes", report.bytes},
                    {"colour_clipped", report.colour_clipped},
                    {"ks_clipped", report.ks_clipped},
                    {"alpha_clamped", report.alpha_clamped},
                    {"alpha_limits", report.alpha_limits},
                    {"seconds", report.seconds},
                    {"options",
                     {{"base_url", base},
                      {"iiif_tile", options.iiif_tile},
                      {"deepzoom_tile", options.deepzoom_tile},
                      {"jpeg_quality", options.jpeg_quality},
                      {"max_whole_size", options.max_whole_size}}},
                    {"provenance", copy.manifest.provenance}};
  TOILE_RETURN_IF_ERROR(WriteFileAtomic(out / "export.json", Text(doc)));
  return report;
}

}  // namespace toile::render
