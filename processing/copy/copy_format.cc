// The digital copy on disk: its validation, its writing (each texture compressed as asked or
// as measured smallest) and its reading, which refuses a file that lies about itself.
#include <tbb/parallel_for.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "copy_files.h"
#include "toile/core/files.h"
#include "toile/core/heightfield.h"
#include "toile/core/validate.h"
#include "toile/processing/copy/digital_copy.h"

namespace toile::processing {
namespace copy_files {

const std::vector<TextureSpec>& Textures() {
  static const std::vector<TextureSpec> specs{
      {"geometry", {"h", "nx", "ny"}, &DigitalCopy::geometry},
      {"rho_d", {"R", "G", "B"}, &DigitalCopy::rho_d},
      {"rho_s", {"R", "G", "B"}, &DigitalCopy::rho_s},
      {"lobe", {"Cx", "Cy", "Cz", "k"}, &DigitalCopy::lobe}};
  return specs;
}

std::vector<ExrPlane> Planes(const Image<float>& image, const std::vector<std::string>& channels) {
  std::vector<ExrPlane> planes;
  for (size_t c = 0; c < channels.size(); ++c)
    planes.push_back({channels[c], image.view(), int(c)});
  return planes;
}

ExrWriteOptions TextureOptions(ExrCompression compression) {
  ExrWriteOptions o;
  o.pixel = ExrPixel::kHalf;
  o.compression = compression;
  o.attributes["toile:kind"] = "digital-copy";
  o.durability = Durability::kFsync;
  return o;
}

}  // namespace copy_files

using namespace copy_files;

namespace {

constexpr const char* kManifestFile = "manifest.json";

ExrCompression ToExr(CopyCompression c) {
  switch (c) {
    case CopyCompression::kNone:
      return ExrCompression::kNone;
    case CopyCompression::kRle:
      return ExrCompression::kRle;
    case CopyCompression::kZips:
      return ExrCompression::kZips;
    case CopyCompression::kPiz:
      return ExrCompression::kPiz;
    case CopyCompression::kPxr24:
      return ExrCompression::kPxr24;
    case CopyCompression::kZip:
    case CopyCompression::kAuto:
      break;
  }
  return ExrCompression::kZip;
}

uint32_t Crc32(std::span<const uint8_t> bytes) {
  uLong crc = crc32(0L, Z_NULL, 0);
  size_t done = 0;
  while (done < bytes.size()) {
    const uInt chunk = uInt(std::min<size_t>(bytes.size() - done, 1u << 30));
    crc = crc32(crc, bytes.data() + done, chunk);
    done += chunk;
  }
  return uint32_t(crc);
}

Error Corrupt(const std::filesystem::path& file, std::string_view field, std::string_view what) {
  return Error(ErrorCode::kCorrupt, fmt::format("'{}': {}: {}", file.string(), field, what),
               std::string(field));
}

// A number of the manifest that T holds, or an error naming it: nlohmann's conversion of one T
// does not hold is undefined behaviour.
template <typename T>
Result<T> NumberOf(const nlohmann::json& value, const std::filesystem::path& file,
                   std::string_view key) {
  if (!value.is_number()) return std::unexpected(Corrupt(file, key, "not a number"));
  const double number = value.get<double>();
  // Integers: |value| < 2^digits, which T holds exactly (the bound itself does not fit).
  const double limit = std::ldexp(1.0, std::numeric_limits<T>::digits);
  const bool fits =
      std::is_integral_v<T>
          ? number == std::trunc(number) && number < limit &&
                number >= (std::is_signed_v<T> ? -limit : 0.0)
          : std::isfinite(number) && std::abs(number) <= double(std::numeric_limits<T>::max());
  if (!fits)
    return std::unexpected(
        Corrupt(file, key, fmt::format("{} is out of range for this field", value.dump())));
  if constexpr (std::is_integral_v<T>) {
    if (value.is_number_unsigned()) return static_cast<T>(value.get<uint64_t>());
    if (value.is_number_integer()) return static_cast<T>(value.get<int64_t>());
  }
  return static_cast<T>(number);
}

// A manifest field of the expected JSON type, or an error naming it.
template <typename T>
Result<T> Field(const nlohmann::json& doc, const std::filesystem::path& file,
                std::string_view key) {
  const size_t dot = key.rfind('.');
  const auto it = doc.find(dot == std::string_view::npos ? key : key.substr(dot + 1));
  if (it == doc.end()) return std::unexpected(Corrupt(file, key, "missing"));
  if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
    return NumberOf<T>(*it, file, key);
  } else {
    try {
      return it->get<T>();
    } catch (const nlohmann::json::exception&) {
      return std::unexpected(
          Corrupt(file, key, fmt::format("not of the right type ({})", it->dump())));
    }
  }
}

}  // namespace

Status ValidateCopy(const DigitalCopy& copy, std::string_view what) {
  const CopyManifest& m = copy.manifest;
  auto bad = [&](std::string_view field, std::string message) -> Status {
    return std::unexpected(Error(
        ErrorCode::kCorrupt, fmt::format("{}: {}: {}", what, field, message), std::string(field)));
  };
  if (m.format_version != kCopyFormatVersion)
    return bad("format_version",
               fmt::format("{} (this build reads {})", m.format_version, kCopyFormatVersion));
  if (m.width < 2 || m.height < 2)
    return bad("width", fmt::format("{} x {} texels: at least 2 x 2", m.width, m.height));
  if (!(m.pitch_mm > 0) || !std::isfinite(m.pitch_mm))
    return bad("pitch_mm", fmt::format("{}: must be > 0", m.pitch_mm));
  if (!(m.min_height_mm <= m.bump_plane_mm && m.bump_plane_mm <= m.max_height_mm))
    return bad("bump_plane_mm", fmt::format("{} must lie in [min_height_mm {}, max_height_mm {}]",
                                            m.bump_plane_mm, m.min_height_mm, m.max_height_mm));
  if (auto s = m.blend.Validate(); !s) return bad("blend", s.error().message());
  for (const TextureSpec& spec : Textures()) {
    const Image<float>& image = copy.*spec.image;
    if (image.width() != m.width || image.height() != m.height)
      return bad(spec.name, fmt::format("{} x {} texels where the manifest says {} x {}",
                                        image.width(), image.height(), m.width, m.height));
    if (image.channels() != int(spec.channels.size()))
      return bad(spec.name,
                 fmt::format("{} channels, expected {}", image.channels(), spec.channels.size()));
    for (int j = 0; j < image.height(); ++j)
      for (int i = 0; i < image.width(); ++i)
        for (int c = 0; c < image.channels(); ++c)
          if (!std::isfinite(image(i, j, c)))
            return bad(spec.name, fmt::format("channel {} is not finite at texel ({}, {})",
                                              spec.channels[size_t(c)], i, j));
  }
  for (int j = 0; j < m.height; ++j)
    for (int i = 0; i < m.width; ++i) {
      const float h = copy.geometry(i, j, 0), nx = copy.geometry(i, j, 1),
                  ny = copy.geometry(i, j, 2);
      if (h < m.min_height_mm - 1e-3f || h > m.max_height_mm + 1e-3f)
        return bad("geometry",
                   fmt::format("h = {} mm at texel ({}, {}) outside [min_height_mm, max_height_mm]",
                               h, i, j));
      if (nx * nx + ny * ny > 1.0001f)
        return bad("geometry",
                   fmt::format("normal (nx, ny) longer than 1 at texel ({}, {})", i, j));
      const float k = copy.lobe(i, j, 3);
      if (k < 1 || k > 500)
        return bad("lobe", fmt::format("k = {} at texel ({}, {}): must be in [1, 500]", k, i, j));
      for (int c = 0; c < 3; ++c)
        if (copy.rho_d(i, j, c) < 0 || copy.rho_s(i, j, c) < 0)
          return bad(copy.rho_d(i, j, c) < 0 ? "rho_d" : "rho_s",
                     fmt::format("negative at texel ({}, {})", i, j));
    }
  for (size_t b = 0; b < copy.boxes.size(); ++b) {
    const ReliefBox& box = copy.boxes[b];
    const bool inside = box.u >= 0 && box.v >= 0 && box.width > 0 && box.height > 0 &&
                        box.u + box.width <= m.width && box.v + box.height <= m.height &&
                        box.umax >= box.u && box.umax < box.u + box.width && box.vmax >= box.v &&
                        box.vmax < box.v + box.height;
    if (!inside)
      return bad(
          fmt::format("boxes[{}]", b),
          fmt::format("texels [{}, {}) x [{}, {}) (highest at {}, {}) not inside the {} x {} grid",
                      box.u, box.u + box.width, box.v, box.v + box.height, box.umax, box.vmax,
                      m.width, m.height));
    if (!std::isfinite(box.hmax_mm) || box.hmax_mm > m.max_height_mm + 1e-3f)
      return bad(fmt::format("boxes[{}]", b),
                 fmt::format("hmax {} mm above max_height_mm", box.hmax_mm));
  }
  return Ok();
}

Result<CopyWriteReport> WriteCopy(const std::filesystem::path& dir, const DigitalCopy& copy,
                                  CopyCompression compression) {
  TOILE_RETURN_IF_ERROR(ValidateCopy(copy));
  TOILE_RETURN_IF_ERROR(CreateDirectories(dir));
  const CopyManifest& m = copy.manifest;
  CopyWriteReport report;
  nlohmann::json textures = nlohmann::json::object();
  // Every texture in every compression tried, encoded in parallel; each keeps its smallest
  // (the first of kLossless's order on a tie).
  const auto& specs = Textures();
  std::vector<ExrCompression> tried(kLossless.begin(), kLossless.end());
  if (compression != CopyCompression::kAuto) tried = {ToExr(compression)};
  std::vector<Result<std::vector<uint8_t>>> encoded(specs.size() * tried.size());
  tbb::parallel_for(size_t(0), encoded.size(), [&](size_t n) {
    const TextureSpec& spec = specs[n / tried.size()];
    encoded[n] = EncodeExrPlanes(Planes(copy.*spec.image, spec.channels),
                                 TextureOptions(tried[n % tried.size()]));
  });
  for (size_t t = 0; t < specs.size(); ++t) {
    const TextureSpec& spec = specs[t];
    std::vector<uint8_t> best;
    ExrCompression chosen = tried.front();
    for (size_t c = 0; c < tried.size(); ++c) {
      TOILE_ASSIGN_OR_RETURN(auto bytes, std::move(encoded[t * tried.size() + c]));
      if (best.empty() || bytes.size() < best.size()) {
        best = std::move(bytes);
        chosen = tried[c];
      }
    }
    const std::string file = std::string(spec.name) + ".exr";
    TOILE_RETURN_IF_ERROR(WriteFileAtomic(dir / file, best));
    textures[spec.name] = {{"file", file},
                           {"channels", spec.channels},
                           {"compression", EnumToString(chosen)},
                           {"bytes", best.size()},
                           {"crc32", fmt::format("{:08x}", Crc32(best))}};
    report.files.push_back({file, chosen, best.size()});
  }
  nlohmann::json boxes = nlohmann::json::array();
  for (const ReliefBox& b : copy.boxes)
    boxes.push_back({b.u, b.v, b.width, b.height, b.hmax_mm, b.umax, b.vmax});
  const nlohmann::json blend = {{"r", EnumToString(m.blend.r)},
                                {"k", m.blend.k},
                                {"eps_min", m.blend.eps_min},
                                {"eps_max", m.blend.eps_max}};
  const nlohmann::json doc = {
      {"format", "toile-digital-copy"},
      {"format_version", m.format_version},
      {"width", m.width},
      {"height", m.height},
      {"pitch_mm", m.pitch_mm},
      {"size_mm", {m.WidthMm(), m.HeightMm()}},
      {"delta0", m.delta0},
      {"cell_texels", m.cell_texels},
      {"bump_plane_mm", m.bump_plane_mm},
      {"min_height_mm", m.min_height_mm},
      {"max_height_mm", m.max_height_mm},
      {"blend", blend},
      {"provenance", m.provenance},
      {"textures", textures},
      {"box_fields", {"u", "v", "width", "height", "hmax_mm", "umax", "vmax"}},
      {"boxes", boxes}};
  const std::string text = doc.dump(1) + "\n";
  TOILE_RETURN_IF_ERROR(WriteFileAtomic(dir / kManifestFile, text));
  report.files.push_back({kManifestFile, ExrCompression::kNone, text.size()});
  for (const auto& f : report.files) report.total_bytes += f.bytes;
  report.bytes_per_texel = double(report.total_bytes) / double(copy.Texels());
  return report;
}

namespace {

// The manifest's JSON, refused unless it is a Toile digital copy's.
Result<nlohmann::json> ReadManifestJson(const std::filesystem::path& dir) {
  const std::filesystem::path manifest_path = dir / kManifestFile;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec))
    return MakeError(ErrorCode::kNotFound,
                     "'{}' is not a directory (a digital copy is a directory with {})",
                     dir.string(), kManifestFile);
  if (!std::filesystem::exists(manifest_path, ec))
    return MakeError(ErrorCode::kNotFound,
                     "'{}' is not a digital copy: it has no {} (make one with toile copy)",
                     dir.string(), kManifestFile);
  TOILE_ASSIGN_OR_RETURN(std::string text, ReadFileText(manifest_path));
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    return MakeError(ErrorCode::kCorrupt, "'{}' is not valid JSON (truncated?): {}",
                     manifest_path.string(), e.what());
  }
  if (!doc.is_object() || !doc.contains("format") || doc["format"] != "toile-digital-copy")
    return MakeError(ErrorCode::kCorrupt,
                     "'{}' is not a Toile digital copy's manifest (format is not "
                     "\"toile-digital-copy\")",
                     manifest_path.string());
  return doc;
}

// The manifest's fields but its textures and boxes; a version 1 manifest (the paper's blend
// ratio) read as the current version.
Result<CopyManifest> ManifestFields(const nlohmann::json& doc, const std::filesystem::path& f) {
  CopyManifest m;
  TOILE_ASSIGN_OR_RETURN(m.format_version, Field<int>(doc, f, "format_version"));
  if (m.format_version != 1 && m.format_version != kCopyFormatVersion)
    return MakeError(ErrorCode::kUnsupported,
                     "'{}': format_version {}: this build reads versions 1 to {}", f.string(),
                     m.format_version, kCopyFormatVersion);
  TOILE_ASSIGN_OR_RETURN(m.width, Field<int>(doc, f, "width"));
  TOILE_ASSIGN_OR_RETURN(m.height, Field<int>(doc, f, "height"));
  TOILE_ASSIGN_OR_RETURN(m.pitch_mm, Field<double>(doc, f, "pitch_mm"));
  TOILE_ASSIGN_OR_RETURN(m.delta0, Field<double>(doc, f, "delta0"));
  TOILE_ASSIGN_OR_RETURN(m.cell_texels, Field<int>(doc, f, "cell_texels"));
  TOILE_ASSIGN_OR_RETURN(m.bump_plane_mm, Field<float>(doc, f, "bump_plane_mm"));
  TOILE_ASSIGN_OR_RETURN(m.min_height_mm, Field<float>(doc, f, "min_height_mm"));
  TOILE_ASSIGN_OR_RETURN(m.max_height_mm, Field<float>(doc, f, "max_height_mm"));
  TOILE_ASSIGN_OR_RETURN(auto blend, Field<nlohmann::json>(doc, f, "blend"));
  if (m.format_version == 1) {
    m.blend.r = BlendRatio::kIbOverCi;
    m.format_version = kCopyFormatVersion;
  } else {
    TOILE_ASSIGN_OR_RETURN(const std::string r, Field<std::string>(blend, f, "blend.r"));
    const auto parsed = EnumFromString<BlendRatio>(r);
    if (!parsed)
      return std::unexpected(
          Corrupt(f, "blend.r", fmt::format("\"{}\" is none of {}", r, EnumChoices<BlendRatio>())));
    m.blend.r = *parsed;
  }
  TOILE_ASSIGN_OR_RETURN(m.blend.k, Field<double>(blend, f, "blend.k"));
  TOILE_ASSIGN_OR_RETURN(m.blend.eps_min, Field<double>(blend, f, "blend.eps_min"));
  TOILE_ASSIGN_OR_RETURN(m.blend.eps_max, Field<double>(blend, f, "blend.eps_max"));
  TOILE_ASSIGN_OR_RETURN(m.provenance,
                         (Field<std::map<std::string, std::string>>(doc, f, "provenance")));
  if (m.width < 2 || m.height < 2 || int64_t(m.width) * m.height > (int64_t(1) << 31))
    return std::unexpected(Corrupt(
        f, "width", fmt::format("{} x {} texels is not a plausible size", m.width, m.height)));
  return m;
}

// Each texture the manifest lists, checked against its size and CRC-32 before it is decoded.
Status ReadTextures(const nlohmann::json& doc, const std::filesystem::path& dir,
                    const std::filesystem::path& f, DigitalCopy& copy) {
  TOILE_ASSIGN_OR_RETURN(auto textures, Field<nlohmann::json>(doc, f, "textures"));
  for (const TextureSpec& spec : Textures()) {
    const std::string key = std::string("textures.") + spec.name;
    if (!textures.contains(spec.name)) return std::unexpected(Corrupt(f, key, "missing"));
    const nlohmann::json& t = textures[spec.name];
    TOILE_ASSIGN_OR_RETURN(std::string file, Field<std::string>(t, f, key + ".file"));
    TOILE_ASSIGN_OR_RETURN(uint64_t size, Field<uint64_t>(t, f, key + ".bytes"));
    TOILE_ASSIGN_OR_RETURN(std::string crc, Field<std::string>(t, f, key + ".crc32"));
    if (file.find('/') != std::string::npos || file.find("..") != std::string::npos)
      return std::unexpected(
          Corrupt(f, key + ".file", fmt::format("'{}' is not a file name inside the copy", file)));
    const std::filesystem::path path = dir / file;
    TOILE_ASSIGN_OR_RETURN(auto bytes, ReadFileBytes(path));
    if (bytes.size() != size)
      return MakeError(ErrorCode::kCorrupt,
                       "'{}' has {} bytes where the manifest says {} (truncated or replaced)",
                       path.string(), bytes.size(), size);
    if (fmt::format("{:08x}", Crc32(bytes)) != crc)
      return MakeError(ErrorCode::kCorrupt,
                       "'{}': CRC-32 {:08x} where the manifest says {} (the file is damaged)",
                       path.string(), Crc32(bytes), crc);
    TOILE_ASSIGN_OR_RETURN(ExrImage image, DecodeExr(bytes, path, spec.channels));
    copy.*spec.image = std::move(image.pixels);
  }
  return Ok();
}

// The relief boxes, each between the bump plane and the highest height.
Status ReadBoxes(const nlohmann::json& doc, const std::filesystem::path& f, DigitalCopy& copy) {
  const CopyManifest& m = copy.manifest;
  TOILE_ASSIGN_OR_RETURN(auto boxes, Field<nlohmann::json>(doc, f, "boxes"));
  if (!boxes.is_array()) return std::unexpected(Corrupt(f, "boxes", "not an array"));
  for (size_t b = 0; b < boxes.size(); ++b) {
    const nlohmann::json& e = boxes[b];
    const std::string key = fmt::format("boxes[{}]", b);
    if (!e.is_array() || e.size() != 7)
      return std::unexpected(Corrupt(f, key, "not [u, v, width, height, hmax_mm, umax, vmax]"));
    ReliefBox box;
    for (auto [k, field] : {std::pair{0, &box.u},
                            {1, &box.v},
                            {2, &box.width},
                            {3, &box.height},
                            {5, &box.umax},
                            {6, &box.vmax}}) {
      TOILE_ASSIGN_OR_RETURN(*field, NumberOf<int>(e[k], f, key));
    }
    TOILE_ASSIGN_OR_RETURN(box.hmax_mm, NumberOf<float>(e[4], f, key));
    box.bottom_mm = m.bump_plane_mm;
    box.top_mm = m.max_height_mm;
    copy.boxes.push_back(box);
  }
  return Ok();
}

}  // namespace

Result<DigitalCopy> ReadCopy(const std::filesystem::path& dir) {
  const std::filesystem::path manifest_path = dir / kManifestFile;
  TOILE_ASSIGN_OR_RETURN(const nlohmann::json doc, ReadManifestJson(dir));
  DigitalCopy copy;
  TOILE_ASSIGN_OR_RETURN(copy.manifest, ManifestFields(doc, manifest_path));
  TOILE_RETURN_IF_ERROR(ReadTextures(doc, dir, manifest_path, copy));
  TOILE_RETURN_IF_ERROR(ReadBoxes(doc, manifest_path, copy));
  TOILE_RETURN_IF_ERROR(ValidateCopy(copy, fmt::format("'{}'", dir.string())));
  return copy;
}

}  // namespace toile::processing
