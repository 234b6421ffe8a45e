// A digital copy for the web and for the heritage viewers (issue 26): its colour under a canonical
// light as a IIIF Image API 3.0 service of level 0 (static tiles and info.json), a IIIF
// Presentation 3 manifest that shows it, and the copy's reflectance as an OpenLIME BRDF layer
// (kd, ks, normals and gloss as Deep Zoom pyramids, with the JSON the layer reads).
// docs/web-export.md gives the layout and the conversions.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>

#include "toile/core/error.h"
#include "toile/core/image.h"
#include "toile/processing/copy/digital_copy.h"
#include "toile/render/renderer.h"

namespace toile::render {

struct WebExportOptions {
  // Where the export's directory will be served from: IIIF ids are absolute URLs.
  std::string base_url = "http://localhost:8000";
  std::string label;  // the manifest's label; empty: "Toile digital copy, W x H mm"
  Light light;        // the colour's canonical light (azimuth 135°, elevation 45°)
  int iiif_tile = 512;
  int deepzoom_tile = 254;    // each tile overlaps its neighbours by one pixel
  int jpeg_quality = 95;      // IIIF's tiles (level 0 asks for JPEG), full chroma
  int max_whole_size = 4096;  // the largest whole image listed in info.json's sizes

  Status Validate() const;
};

// OpenLIME's isotropic Ward lobe (its BRDF layer's shading) that matches a Lafortune lobe of
// exponent k where OpenLIME looks, along the normal: the same peak and the same fall-off about
// it (cos^k θ against Ward's exp(-tan²(θ/2) / α²)). ks = rho_s * scale.
struct WardLobe {
  double alpha = 0;
  double scale = 0;
};
WardLobe WardOfLafortune(double k);

// The copy's colour, linear RGB, one pixel a texel with row 0 at the top of the painting: the
// renderer's shading seen along the canvas's normal under a distant light, divided by the
// light's cosine to the canvas, so that a white Lambertian canvas is 1.
Image<float> CanonicalColour(const DigitalCopy& copy, const Light& light);

struct WebExportReport {
  int width = 0, height = 0;
  int iiif_files = 0, deepzoom_files = 0;
  double colour_clipped = 0;  // fraction of texels brighter than white under the canonical light
  double ks_clipped = 0;      // fraction of texels whose Ward scale is beyond 1
  double alpha_clamped = 0;   // fraction of glossy texels whose α is beyond alpha_limits
  std::array<double, 2> alpha_limits{0, 0};
  uint64_t bytes = 0;
  double seconds = 0;
};

// Writes the export into `out` (created; files already there are replaced): manifest.json,
// iiif/colour/, openlime/ and export.json (the report, written last).
Result<WebExportReport> ExportWeb(const DigitalCopy& copy, const std::filesystem::path& out,
                                  const WebExportOptions& options);

}  // namespace toile::render
