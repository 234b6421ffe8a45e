// The API's Prometheus metrics.
#include "api_parts.h"

namespace toile::daemon::api {

std::string Metrics(const Service& service, int event_streams) {
  const ServiceCounters& c = service.counters();
  std::string out;
  auto metric = [&](std::string_view name, std::string_view type, std::string_view help,
                    double value) {
    out += fmt::format("# HELP {0} {1}\n# TYPE {0} {2}\n{0} {3}\n", name, help, type, value);
  };
  metric("toile_frames_captured_total", "counter", "Frames captured and recorded.", c.frames);
  metric("toile_frame_bytes_written_total", "counter", "Bytes of frame files written.", c.bytes);
  metric("toile_device_reconnects_total", "counter", "Devices reopened after they went away.",
         c.reconnects);
  metric("toile_device_errors_total", "counter", "Sessions that ended on a device error.",
         c.device_errors);
  metric("toile_sessions_total", "counter", "Scan sessions run (each resume counted).", c.sessions);
  metric("toile_emergency_stops_total", "counter", "Emergency stops requested.", c.estops);
  out += fmt::format(
      "# HELP toile_step_duration_seconds Time from one recorded frame to the next.\n"
      "# TYPE toile_step_duration_seconds summary\n"
      "toile_step_duration_seconds_sum {}\ntoile_step_duration_seconds_count {}\n",
      double(c.step_microseconds) / 1e6, c.steps.load());
  size_t running = 0, queued = 0;
  for (const JobInfo& j : const_cast<Service&>(service).jobs().List()) {
    running += j.state == JobState::kRunning;
    queued += j.state == JobState::kQueued;
  }
  out += fmt::format(
      "# HELP toile_jobs Processing jobs by state.\n# TYPE toile_jobs gauge\n"
      "toile_jobs{{state=\"running\"}} {}\ntoile_jobs{{state=\"queued\"}} {}\n",
      running, queued);
  metric("toile_api_event_streams", "gauge", "Event streams open.", event_streams);
  return out;
}

}  // namespace toile::daemon::api
