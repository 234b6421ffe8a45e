// GigE Vision and USB3 Vision cameras through Aravis 0.8. Registered as "aravis":
//
//   camera: {driver: aravis, serial: "21874512", packet_size: 0, buffers: 8}
//   camera: {driver: aravis, id: "Basler-21874512", region: [0, 0, 2448, 2048]}
//
// A buffer pool whose buffers always go back to the stream. A software-trigger capture returns
// only the frame of its own trigger: frames that arrived before it are dropped, and after a
// capture gave up waiting, the next one first waits out late_frame_ms (dropping that late frame)
// so that it can neither take it nor have its trigger merged into it by a busy camera; a frame
// is never paired with the wrong pattern.
// frames with missing data arrive marked incomplete, never silently; a camera that vanishes is
// reported (kDisconnected) and reopened by Reconnect with backoff, its settings re-applied.
#pragma once

#include <array>
#include <string>

#include "toile/drivers/registry.h"

namespace toile::drivers {

struct AravisCameraOptions {
  std::string driver;
  std::string id;      // the device id as Aravis lists it ("Basler-21874512", "Aravis-Fake-GV01")
  std::string serial;  // or its serial number; neither: the only camera present
  std::array<int, 4> region{0, 0, 0, 0};  // x, y, width, height; width 0: as the camera has it
  int buffers = 8;                        // the stream's buffer pool
  int packet_size = 0;                    // GigE: bytes; 0 negotiates the largest that passes
  bool packet_resend = true;              // GigE: ask for lost packets again
  std::string hardware_trigger_line = "Line1";
  double trigger_settle_ms = 0;     // wait after changing the trigger (some cameras need it)
  double late_frame_ms = 500;       // a triggered frame later than this is taken as lost
  double backoff_initial_ms = 100;  // reconnect backoff
  double backoff_max_ms = 2000;
  bool fake_interface = false;  // also list Aravis' in-process Fake camera ("Fake_1")

  template <typename V>
  void Fields(V& v) {
    v("driver", driver);
    v("id", id);
    v("serial", serial);
    v("region", region);
    v("buffers", buffers);
    v("packet_size", packet_size);
    v("packet_resend", packet_resend);
    v("hardware_trigger_line", hardware_trigger_line);
    v("trigger_settle_ms", trigger_settle_ms);
    v("late_frame_ms", late_frame_ms);
    v("backoff_initial_ms", backoff_initial_ms);
    v("backoff_max_ms", backoff_max_ms);
    v("fake_interface", fake_interface);
  }
  Status Validate() const;
};

Result<AravisCameraOptions> ReadAravisCameraOptions(const ConfigNode& section);

// Registers the "aravis" camera.
Status RegisterAravisDrivers(DeviceRegistry& registry);

}  // namespace toile::drivers
