// DLPC350 HID reports as the projector might send them: a decoded packet encodes back to a
// packet that decodes the same.
#include <span>

#include "fuzz.h"
#include "toile/drivers/lightcrafter.h"

using toile::drivers::HidReport;
using toile::fuzz::Require;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const bool reply = data[0] & 1;
  ++data, --size;
  std::vector<HidReport> reports;
  for (size_t at = 0; at < size; at += 64) {
    HidReport r{};
    std::memcpy(r.data(), data + at, std::min<size_t>(64, size - at));
    reports.push_back(r);
  }
  if (!reports.empty()) (void)toile::drivers::Dlpc350ReportCount(reports[0]);
  auto packet = toile::drivers::DecodeDlpc350(reports, reply);
  if (!packet) return 0;
  const auto encoded = toile::drivers::EncodeDlpc350(*packet, reply);
  auto again = toile::drivers::DecodeDlpc350(encoded, reply);
  Require(bool(again), "an encoded packet decodes");
  Require(again->command == packet->command && again->payload == packet->payload &&
              again->sequence == packet->sequence && again->nack == packet->nack,
          "a packet survives encoding");
  return 0;
}
