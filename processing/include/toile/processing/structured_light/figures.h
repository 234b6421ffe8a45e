// Pictures of the structured-light stages, for people: the 3D map's depth as a colour map, and
// why each pixel was refused.
#pragma once

#include <filesystem>

#include "toile/processing/structured_light/decode.h"
#include "toile/processing/structured_light/triangulate.h"

namespace toile::processing {

// Writes into `directory`: depth.png (Z of valid pixels, turbo colour map between the 1st and
// 99th percentiles; invalid pixels black), flags.png (valid grey; saturated red, low contrast
// blue, doubtful Gray bit yellow, low modulation magenta, phase/Gray mismatch cyan, outside the
// projector green; triangulation refusals white), exposure.png (which exposure of the bracket
// each pixel came from, darker = shorter).
Status WriteDecodeFigures(const std::filesystem::path& directory,
                          const ProjectorCoordinates& merged, const Map3D& map);

}  // namespace toile::processing
