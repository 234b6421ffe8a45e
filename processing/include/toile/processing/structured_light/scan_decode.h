// Decoding a recorded geometry scan: the geometry stream's pattern descriptor says what was
// projected, each event says which pattern and which exposure its frame is; every exposure of
// the bracket is decoded, then the bracket merged.
#pragma once

#include <functional>
#include <stop_token>
#include <vector>

#include "toile/core/recording.h"
#include "toile/processing/structured_light/decode.h"
#include "toile/processing/structured_light/triangulate.h"

namespace toile::processing {

// Every threshold of the chain, as `toile decode --options FILE` reads them.
struct StructuredLightOptions {
  DecodeOptions decode;
  TriangulationOptions triangulation;

  template <typename V>
  void Fields(V& v) {
    v("decode", decode);
    v("triangulation", triangulation);
  }
  Status Validate() const;
};

struct GeometryDecode {
  PatternDescriptor descriptor;
  std::vector<double> exposures_us;
  std::vector<ProjectorCoordinates> per_exposure;
  ProjectorCoordinates merged;
};

// Errors name the recording and the frame: a missing pattern, frames of different sizes or
// depths, a descriptor that does not match the frames. `progress(done, total)` is called per frame;
// a stop requested through `stop` ends the decoding with kCancelled.
Result<GeometryDecode> DecodeGeometryScan(const Recording& recording, const DecodeOptions& options,
                                          const std::function<void(int, int)>& progress = {},
                                          std::stop_token stop = {});
// The same for the events of `stream` that `select` keeps (all when empty): e.g. the
// calibration stream's frames of one board pose.
Result<GeometryDecode> DecodeStructuredLightStream(
    const Recording& recording, std::string_view stream,
    const std::function<bool(const EventDoc&)>& select, const DecodeOptions& options,
    const std::function<void(int, int)>& progress = {}, std::stop_token stop = {});

}  // namespace toile::processing
