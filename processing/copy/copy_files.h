// The digital copy's textures as files: which image of the copy each file holds, in which
// channels, and how it is written. Shared by the format (copy_format.cc) and the compression
// survey (compression_survey.cc); private to processing.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "toile/core/image_io.h"
#include "toile/processing/copy/digital_copy.h"

namespace toile::processing::copy_files {

struct TextureSpec {
  const char* name;  // the file is name + ".exr"
  std::vector<std::string> channels;
  Image<float> DigitalCopy::*image;
};

// The copy's four textures, in the manifest's order.
const std::vector<TextureSpec>& Textures();

// Every lossless compression OpenEXR offers for half floats, in the order they are tried.
inline constexpr std::array<ExrCompression, 6> kLossless{
    ExrCompression::kNone, ExrCompression::kRle, ExrCompression::kZips,
    ExrCompression::kZip,  ExrCompression::kPiz, ExrCompression::kPxr24};

std::vector<ExrPlane> Planes(const Image<float>& image, const std::vector<std::string>& channels);
// Half floats, `compression`, fsynced.
ExrWriteOptions TextureOptions(ExrCompression compression);

}  // namespace toile::processing::copy_files
