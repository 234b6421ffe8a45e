// The digital copy (the paper's section 5): what the renderer needs and nothing else. Four
// half-float OpenEXR textures on the heightfield's grid — geometry (h, nx, ny), rho_d (RGB),
// rho_s (RGB), lobe (Cx, Cy, Cz, k) — the relief boxes and a manifest. See docs/digital-copy.md.
//
// Texel (i, j) lies at (i, j) * pitch_mm in the copy's frame (x right, y up, z out of the canvas,
// mm); the copy covers x in [0, (width - 1) * pitch], y in [0, (height - 1) * pitch].
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "toile/core/config.h"
#include "toile/core/error.h"
#include "toile/core/image.h"
#include "toile/core/image_io.h"
#include "toile/processing/heightfield/relief.h"

namespace toile::processing {

// Version 2 added blend.r; a version 1 manifest is read as r = ib_over_ci, what its K was set for.
inline constexpr int kCopyFormatVersion = 2;

// What r measures for box I (its highest point), B (I's projection on the bump plane along the
// view) and the camera C. The paper's |IB| / |CI| is (h - plane) / cos(theta) / |CI|: it does not
// tend to 0 face-on, as the paper says r does. The parallax |I'B| / |CI|, I' the foot of I on
// the plane, is (h - plane) tan(theta) / |CI|: what the plane would shift the box's top by, 0
// face-on; it is the default (docs/rendering.md has both measured).
enum class BlendRatio { kParallax, kIbOverCi };
}  // namespace toile::processing

template <>
struct toile::EnumNames<toile::processing::BlendRatio> {
  static constexpr std::pair<toile::processing::BlendRatio, std::string_view> kValues[] = {
      {toile::processing::BlendRatio::kParallax, "parallax"},
      {toile::processing::BlendRatio::kIbOverCi, "ib_over_ci"}};
};

namespace toile::processing {

// The adaptive blend's defaults: alpha = clamp((K r - eps_min) / (eps_max - eps_min), 0, 1)
// (DESIGN.md, Render). With the parallax: no box at the far face-on view of the default painting
// (the speed goal), the boxes with the least relief in at the far grazing one (docs/rendering.md).
struct BlendDefaults {
  BlendRatio r = BlendRatio::kParallax;
  double k = 300;
  double eps_min = 0.5;
  double eps_max = 0.55;

  template <typename V>
  void Fields(V& v) {
    v("r", r);
    v("k", k);
    v("eps_min", eps_min);
    v("eps_max", eps_max);
  }
  Status Validate() const;
};

struct CopyManifest {
  int format_version = kCopyFormatVersion;
  int width = 0, height = 0;  // texels
  double pitch_mm = 0;
  double delta0 = 0;        // the bump plane as a fraction of the maximum height
  int cell_texels = 0;      // n, the boxes' cell size
  float bump_plane_mm = 0;  // every box spans [bump_plane_mm, max_height_mm]
  float min_height_mm = 0, max_height_mm = 0;
  BlendDefaults blend;
  std::map<std::string, std::string> provenance;  // where the maps came from, the tool, the date

  double WidthMm() const { return (width - 1) * pitch_mm; }
  double HeightMm() const { return (height - 1) * pitch_mm; }
};

struct DigitalCopy {
  CopyManifest manifest;
  Image<float> geometry;  // h (mm), nx, ny; nz = sqrt(1 - nx^2 - ny^2)
  Image<float> rho_d;     // R, G, B (1/sr)
  Image<float> rho_s;     // R, G, B
  Image<float> lobe;      // Cx, Cy, Cz, k (gauge Cz = 1, core/lafortune.h)
  std::vector<ReliefBox> boxes;

  size_t Texels() const { return size_t(manifest.width) * size_t(manifest.height); }
};

// Sizes agree, channels present, every value finite, normals of length <= 1, k in [1, 500],
// boxes inside the grid and between the bump plane and the maximum height. The error names
// `what` (a directory or "copy") and the field.
Status ValidateCopy(const DigitalCopy& copy, std::string_view what = "copy");

// What a copy is made of, on one grid. `valid` and `fitted` may be empty (all valid / fitted);
// the holes they leave are filled from the nearest valid texels, so that the copy has no NaN.
// The copy's own relief classification: the bump plane just above the canvas's weave, so that
// the impasto is in boxes (docs/digital-copy.md gives the figures at the classification's 0.3).
inline ReliefOptions CopyReliefDefaults() {
  ReliefOptions o;
  o.delta0 = 0.04;
  return o;
}

struct CopySources {
  ConstImageView<float> height;   // mm, NaN where invalid
  ConstImageView<uint8_t> valid;  // 255 valid; may be empty
  ConstImageView<float> normal;   // nx, ny, nz
  ConstImageView<float> rho_d, rho_s, lobe;
  ConstImageView<uint8_t> fitted;  // 255 fitted; may be empty
  double pitch_mm = 0;
  ReliefOptions relief = CopyReliefDefaults();
  BlendDefaults blend;
  std::map<std::string, std::string> provenance;
};

// Quantises every map to half (the copy as it will be read back), fills the holes, classifies
// the relief on the quantised heights and lists its boxes.
Result<DigitalCopy> AssembleCopy(const CopySources& sources);

// The heights of a copy as a Heightfield (all valid), to classify them again with other options.
Heightfield CopyHeightfield(const DigitalCopy& copy);

// kAuto encodes each texture with every lossless compression and keeps the smallest.
enum class CopyCompression { kAuto, kNone, kRle, kZips, kZip, kPiz, kPxr24 };

struct CopyFileSize {
  std::string file;
  ExrCompression compression = ExrCompression::kZip;  // EXR files only
  uint64_t bytes = 0;
};

struct CopyWriteReport {
  std::vector<CopyFileSize> files;  // every file of the copy, the manifest included
  uint64_t total_bytes = 0;
  double bytes_per_texel = 0;
};

// COPY/{geometry,rho_d,rho_s,lobe}.exr and manifest.json (the manifest, the boxes and each
// file's size and CRC-32, written last).
Result<CopyWriteReport> WriteCopy(const std::filesystem::path& directory, const DigitalCopy& copy,
                                  CopyCompression compression = CopyCompression::kAuto);

// Reads and validates; a missing, truncated, altered or foreign file is refused with its name.
Result<DigitalCopy> ReadCopy(const std::filesystem::path& directory);

// Every lossless compression's size for each texture, for the format's documentation.
struct CompressionMeasurement {
  std::string texture;
  std::vector<std::pair<ExrCompression, uint64_t>> bytes;
};
Result<std::vector<CompressionMeasurement>> MeasureCopyCompressions(const DigitalCopy& copy);

// The triangles of a grid of columns x rows vertices (vertex (i, j) at j * columns + i): two a
// quad, split along the diagonal from (i, j) to (i + 1, j + 1): the mesh export's and the mesh
// mode's of both renderers. (The Embree scenes of the simulator and the visibility rays are
// quads of their own.)
std::vector<uint32_t> GridTriangles(int columns, int rows);

// The heightfield as a triangle mesh with per-vertex colour (the albedo rho_d * pi, sRGB), every
// `step`-th texel: binary PLY (mm) for MeshLab, and glTF 2.0 binary (.glb, metres, y up) for
// Blender and the web.
Status WriteCopyPly(const std::filesystem::path& path, const DigitalCopy& copy, int step = 1);
Status WriteCopyGltf(const std::filesystem::path& path, const DigitalCopy& copy, int step = 1);

}  // namespace toile::processing
