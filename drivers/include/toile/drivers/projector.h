// The projector interface. Implementations: sim, lightcrafter (DLPC350 over USB HID),
// display (a plain HDMI projector as a full-screen window), replay.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "toile/core/image.h"
#include "toile/drivers/device.h"

namespace toile::drivers {

struct ProjectorCapabilities {
  int width = 0;
  int height = 0;
  int max_patterns = 0;  // longest sequence the device holds at once; 0 = no limit
  std::vector<TriggerMode> trigger_modes;
};

// Patterns are 8-bit, one channel, at the projector's resolution.
struct PatternSequence {
  std::string id;  // names the sequence in logs and recordings (e.g. its descriptor's hash)
  std::vector<Image<uint8_t>> patterns;
};

// Whether a sequence fits the projector; the error names the pattern and what is wrong.
Status ValidateSequence(const ProjectorCapabilities& capabilities, const PatternSequence& sequence);

class Projector : public Device {
 public:
  virtual ProjectorCapabilities Capabilities() const = 0;
  // Uploads or caches the sequence; validated first.
  virtual Status Prepare(const PatternSequence& sequence, Milliseconds timeout) = 0;
  // Shows pattern `index` of the prepared sequence and returns once it is on screen.
  virtual Status Show(int index, Milliseconds timeout, std::stop_token stop = {}) = 0;
  // A uniform level: 0 is black, 255 white.
  virtual Status ShowSolid(uint8_t level, Milliseconds timeout) = 0;
  // With kHardware the projector emits a trigger to the camera for each pattern shown.
  virtual Status SetTriggerOutput(TriggerMode mode) = 0;
  // The pattern on screen: its index, or nullopt for a solid level or nothing yet.
  virtual std::optional<int> Showing() const = 0;
};

}  // namespace toile::drivers
