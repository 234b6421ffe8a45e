#include "toile/daemon/api.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <set>

#include "toile/core/files.h"
#include "toile/core/log.h"
#include "toile/daemon/http_server.h"

namespace toile::daemon {

namespace fs = std::filesystem;

Result<std::string> LoadOrCreateToken(const fs::path& file) {
  struct stat st {};
  if (lstat(file.c_str(), &st) == 0) {
    if (S_ISLNK(st.st_mode))
      return MakeError(ErrorCode::kPermission,
                       "the API token file '{}' is a symbolic link: give the file itself",
                       file.string());
    if (!S_ISREG(st.st_mode))
      return MakeError(ErrorCode::kPermission, "the API token file '{}' is not a regular file",
                       file.string());
    if (st.st_uid != geteuid())
      return MakeError(ErrorCode::kPermission,
                       "the API token file '{}' belongs to user {}, not to toiled's user {}",
                       file.string(), st.st_uid, geteuid());
    if (st.st_mode & (S_IRWXG | S_IRWXO)) {
      return MakeError(ErrorCode::kPermission,
                       "the API token file '{}' can be read by others (mode {:o}): chmod 600 it",
                       file.string(), st.st_mode & 0777);
    }
    TOILE_ASSIGN_OR_RETURN(std::string token, ReadFileText(file));
    while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back())))
      token.pop_back();
    if (token.size() < 32)
      return MakeError(ErrorCode::kCorrupt,
                       "the API token file '{}' holds no token: remove it to "
                       "have a new one made",
                       file.string());
    return token;
  }
  uint8_t random[32];
  const int urandom = open("/dev/urandom", O_RDONLY | O_CLOEXEC);
  const bool read_all = urandom >= 0 && read(urandom, random, sizeof random) == sizeof random;
  if (urandom >= 0) close(urandom);
  if (!read_all) return MakeError(ErrorCode::kIo, "cannot read /dev/urandom for the API token");
  std::string token;
  for (uint8_t b : random) token += fmt::format("{:02x}", b);
  std::error_code ec;
  fs::create_directories(file.parent_path(), ec);
  const int fd = open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
  if (fd < 0)
    return MakeError(ErrorCode::kIo, "cannot create the API token file '{}': {}", file.string(),
                     std::strerror(errno));
  const std::string line = token + "\n";
  const bool written =
      write(fd, line.data(), line.size()) == ssize_t(line.size()) && fsync(fd) == 0;
  close(fd);
  if (!written)
    return MakeError(ErrorCode::kIo, "cannot write the API token file '{}'", file.string());
  Logger("daemon.api")->info("made the API token in {}", file.string());
  return token;
}

namespace {

int HttpStatus(ErrorCode code) {
  switch (code) {
    case ErrorCode::kInvalidArgument:
    case ErrorCode::kParse:
    case ErrorCode::kUnsupported:
      return 400;
    case ErrorCode::kPermission:
      return 403;
    case ErrorCode::kNotFound:
      return 404;
    case ErrorCode::kBusy:
      return 409;
    case ErrorCode::kDiskFull:
      return 507;
    case ErrorCode::kDisconnected:
    case ErrorCode::kDevice:
    case ErrorCode::kTimeout:
      return 503;
    default:
      return 500;
  }
}

// JSON that cannot throw: text that is not UTF-8 (a path a client sent) is replaced, not thrown.
std::string Dump(const nlohmann::json& body) {
  return body.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

void SendJson(HttpResponse& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.content_type = "application/json";
  res.body = Dump(body);
}

// An error reply names the thing, but no file of this machine: every absolute path is cut to
// its last component ("/var/lib/toile/x/journal.jsonl" -> "journal.jsonl").
std::string WithoutPaths(std::string_view message) {
  std::string out;
  for (size_t i = 0; i < message.size();) {
    const bool starts =
        message[i] == '/' &&
        (i == 0 || std::string_view(" '\"(=:").find(message[i - 1]) != std::string_view::npos);
    if (!starts) {
      out += message[i++];
      continue;
    }
    size_t end = i;
    while (end < message.size() &&
           std::string_view(" '\",);").find(message[end]) == std::string_view::npos)
      ++end;
    const std::string_view path = message.substr(i, end - i);
    const size_t slash = path.find_last_of('/', path.size() > 1 ? path.size() - 2 : 0);
    if (path.find('/', 1) == std::string_view::npos)
      out += path;  // "/metrics", "/": not a file's path
    else
      out += path.substr(slash + 1);
    i = end;
  }
  return out;
}

// A refusal the API words itself (it may quote what the client sent).
void SendError(HttpResponse& res, int status, std::string_view code, std::string_view message) {
  SendJson(res, status, {{"error", {{"status", status}, {"code", code}, {"message", message}}}});
}

// An error from the daemon's own work: its message loses the machine's paths.
void SendError(HttpResponse& res, const Error& error) {
  std::string code(ToString(error.code()));
  std::replace(code.begin(), code.end(), ' ', '_');
  SendError(res, HttpStatus(error.code()), code, WithoutPaths(error.message()));
}

// A request as a route sees it: the HTTP request and the route's decoded path parameters.
struct ApiRequest {
  const HttpRequest& http;
  std::vector<std::string> params;
};

// The request's JSON object, with only the fields `allowed`.
Result<nlohmann::json> Body(const ApiRequest& req, const std::set<std::string>& allowed) {
  if (req.http.body.empty()) return nlohmann::json::object();
  nlohmann::json body = nlohmann::json::parse(req.http.body, nullptr, false);
  if (body.is_discarded()) return MakeError(ErrorCode::kParse, "the request body is not JSON");
  if (!body.is_object())
    return MakeError(ErrorCode::kInvalidArgument, "the request body must be a JSON object");
  for (const auto& [key, value] : body.items()) {
    if (!allowed.contains(key)) {
      std::string known;
      for (const auto& a : allowed) known += (known.empty() ? "" : ", ") + a;
      return MakeError(ErrorCode::kInvalidArgument, "unknown field '{}' (fields: {})", key,
                       known.empty() ? "none" : known);
    }
  }
  return body;
}

Result<std::string> StringField(const nlohmann::json& body, const std::string& key,
                                std::string fallback) {
  if (!body.contains(key)) return fallback;
  if (!body[key].is_string())
    return MakeError(ErrorCode::kInvalidArgument, "field '{}' must be a string", key);
  return body[key].get<std::string>();
}

Result<uint64_t> Number(const std::string& text, std::string_view what) {
  uint64_t value = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || end != text.data() + text.size())
    return MakeError(ErrorCode::kInvalidArgument, "{} '{}' is not a number", what, text);
  return value;
}

using Handler = std::function<void(const ApiRequest&, HttpResponse&)>;

struct Route {
  const char* method;
  std::string path;  // the OpenAPI path: "/api/v1/sessions/{id}", each {name} one segment
  std::string summary;
  // Acts on the rig, a session or a job (the POST and DELETE routes). The OpenAPI document
  // lists the 413 (a body over the limit) for these routes only; the limit holds for every one.
  bool changes = false;
  Handler handler;
  bool open = false;      // served without the token (health only)
  bool reserved = false;  // served on the connections kept for the emergency stop

  // The decoded {parameters} when `path` (as sent, percent-encoded) is this route's; an error
  // (400) when a parameter's encoding is malformed.
  std::optional<Result<std::vector<std::string>>> Match(std::string_view sent) const {
    std::string_view pattern = this->path;
    std::vector<std::string> params;
    for (;;) {
      const size_t p = pattern.find('/'), q = sent.find('/');
      const std::string_view want = pattern.substr(0, p), got = sent.substr(0, q);
      if (want.starts_with('{')) {
        if (got.empty()) return std::nullopt;
        auto decoded = PercentDecode(got);
        if (!decoded)
          return Result<std::vector<std::string>>(
              MakeError(ErrorCode::kInvalidArgument, "a malformed %-escape in the path"));
        params.push_back(std::move(*decoded));
      } else if (want != got) {
        return std::nullopt;
      }
      if ((p == std::string_view::npos) != (q == std::string_view::npos)) return std::nullopt;
      if (p == std::string_view::npos) return Result<std::vector<std::string>>(params);
      pattern.remove_prefix(p + 1);
      sent.remove_prefix(q + 1);
    }
  }
};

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

// How many event streams are open; a stream holds one share while its reply lives.
struct StreamCount {
  std::atomic<int> open{0};
  int max = 0;
};

void SendEvents(Service* service, const ApiRequest& req, HttpResponse& res,
                const std::shared_ptr<StreamCount>& streams) {
  uint64_t after = service->events().last();
  const auto param = req.http.query.find("after");
  const std::string from =
      param != req.http.query.end() ? param->second : req.http.Header("last-event-id");
  if (!from.empty()) {
    auto n = Number(from, "after");
    if (!n) return SendError(res, n.error());
    after = *n;
  }
  if (streams->open.fetch_add(1) >= streams->max) {
    --streams->open;
    return SendError(
        res, 503, "busy",
        fmt::format("{} event streams are open (api.max_event_streams)", streams->max));
  }
  // Given back when the reply, and so the stream, is destroyed.
  std::shared_ptr<void> share(nullptr, [streams](void*) { --streams->open; });
  res.status = 200;
  res.content_type = "text/event-stream";
  res.headers.emplace_back("Cache-Control", "no-cache");
  res.stream = [service, cursor = after, share](const auto& send) mutable {
    if (service->events().closed()) return false;
    std::string out;
    for (const Event& e : service->events().Since(cursor, std::chrono::seconds(1))) {
      out += fmt::format("id: {}\nevent: {}\ndata: {}\n\n", e.id, e.type,
                         e.data.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
      cursor = e.id;
    }
    if (out.empty()) out = ": keep-alive\n\n";
    return send(out);
  };
}

std::vector<Route> Routes(Service* service, std::shared_ptr<StreamCount> streams = nullptr) {
  auto reply = [](HttpResponse& res, const Result<nlohmann::json>& result, int status = 200) {
    if (result)
      SendJson(res, status, *result);
    else
      SendError(res, result.error());
  };
  auto done = [](HttpResponse& res, const Status& status, nlohmann::json ok) {
    if (status)
      SendJson(res, 200, ok);
    else
      SendError(res, status.error());
  };
  std::vector<Route> routes;
  routes.push_back({"GET", "/api/v1/health",
                    "Whether the daemon answers: {\"ok\": true}. The only route served without "
                    "the token; it tells nothing else.",
                    false,
                    [](const auto&, auto& res) {
                      SendJson(res, 200, {{"ok", true}});
                    },
                    true, true});
  routes.push_back({"GET", "/api/v1/status",
                    "The daemon's state: idle, scanning or paused, the session and its progress.",
                    false,
                    [service](const auto&, auto& res) { SendJson(res, 200, service->State()); }});
  routes.push_back({"GET", "/api/v1/devices", "The rig's devices and their configuration sections.",
                    false,
                    [service](const auto&, auto& res) { SendJson(res, 200, service->Devices()); }});
  routes.push_back(
      {"POST", "/api/v1/scans",
       "Starts a scan. Body: {\"plan\": standard|geometry|reflectance|calibration|arm|radiometry, "
       "\"session\": id (optional)}. 202 with the session's id; 409 while another scan runs.",
       true, [service, reply](const auto& req, auto& res) {
         auto result = [&]() -> Result<nlohmann::json> {
           TOILE_ASSIGN_OR_RETURN(nlohmann::json body, Body(req, {"plan", "session"}));
           TOILE_ASSIGN_OR_RETURN(std::string name, StringField(body, "plan", "standard"));
           TOILE_ASSIGN_OR_RETURN(std::string session, StringField(body, "session", ""));
           if (auto plan = acquisition::FindPlan(name); !plan)
             return std::unexpected(plan.error().WithContext("field 'plan'"));
           TOILE_ASSIGN_OR_RETURN(std::string started, service->StartScan(name, session));
           return nlohmann::json{{"session", started}};
         }();
         reply(res, result, 202);
       }});
  routes.push_back({"GET", "/api/v1/sessions",
                    "Every session under the storage root with its state.", false,
                    [service, reply](const auto&, auto& res) { reply(res, service->Sessions()); }});
  routes.push_back({"GET", "/api/v1/sessions/{id}/frames/{seq}",
                    "The frame file of event seq (PNG or TIFF, as recorded).", false,
                    [service](const auto& req, auto& res) {
                      auto path = [&]() -> Result<fs::path> {
                        TOILE_ASSIGN_OR_RETURN(uint64_t seq, Number(req.params[1], "frame"));
                        return service->FramePath(req.params[0], seq);
                      }();
                      if (!path) return SendError(res, path.error());
                      auto bytes = ReadFileText(*path);
                      if (!bytes) return SendError(res, bytes.error());
                      res.body = std::move(*bytes);
                      res.content_type = path->extension() == ".png" ? "image/png" : "image/tiff";
                    }});
  routes.push_back({"GET", "/api/v1/sessions/{id}", "One session: state, plan, events, products.",
                    false, [service, reply](const auto& req, auto& res) {
                      reply(res, service->Session(req.params[0]));
                    }});
  for (const char* action : {"pause", "resume", "abort"}) {
    routes.push_back({"POST", fmt::format("/api/v1/sessions/{{id}}/{}", action),
                      fmt::format("{} the session scanning (between two frames).", action), true,
                      [service, done, action = std::string(action)](const auto& req, auto& res) {
                        const std::string& session = req.params[0];
                        const Status status = action == "pause"    ? service->Pause(session)
                                              : action == "resume" ? service->Resume(session)
                                                                   : service->Abort(session);
                        done(res, status, {{"session", session}, {"requested", action}});
                      }});
  }
  routes.push_back({"POST", "/api/v1/sessions/{id}/resume-interrupted",
                    "Continues an interrupted session after its last complete event.", true,
                    [service, reply](const auto& req, auto& res) {
                      auto resumed = service->ResumeInterrupted(req.params[0]);
                      reply(res,
                            resumed ? Result<nlohmann::json>(nlohmann::json{{"session", *resumed}})
                                    : std::unexpected(resumed.error()),
                            202);
                    }});
  routes.push_back({"POST", "/api/v1/sessions/{id}/process",
                    "Processes a complete session into its products (a job).", true,
                    [service, reply](const auto& req, auto& res) {
                      auto job = service->Process(req.params[0]);
                      reply(res,
                            job ? Result<nlohmann::json>(nlohmann::json{{"job", *job}})
                                : std::unexpected(job.error()),
                            202);
                    }});
  routes.push_back({"GET", "/api/v1/jobs", "The processing jobs.", false,
                    [service](const auto&, auto& res) { SendJson(res, 200, service->Jobs()); }});
  routes.push_back(
      {"DELETE", "/api/v1/jobs/{id}",
       "Cancels a processing job (queued: at once; running: at its next check).", true,
       [service, done](const auto& req, auto& res) {
         auto job = Number(req.params[0], "job");
         if (!job) return SendError(res, job.error());
         done(res, service->jobs().Cancel(*job), {{"job", *job}, {"requested", "cancel"}});
       }});
  routes.push_back(
      {"POST", "/api/v1/estop",
       "Emergency stop: the scan aborted, the arm halted, the lamp off, the projector black; "
       "each device stopped on its own, and the reply says what each one did (200 when every "
       "device stopped, 503 when one did not).",
       true,
       [service](const auto&, auto& res) {
         const EmergencyStopReport report = service->EmergencyStop();
         SendJson(res, report.ok() ? 200 : 503, report.ToJson());
       },
       false, true});
  routes.push_back(
      {"GET", "/api/v1/events",
       "Server-sent events: every step of a scan and every change of a session's or a job's "
       "state, in order. ?after=ID (or Last-Event-ID) resumes after the last one seen.",
       false,
       [service, streams](const auto& req, auto& res) { SendEvents(service, req, res, streams); }});
  routes.push_back({"GET", "/metrics", "Prometheus metrics (text format).", false,
                    [service, streams](const auto&, auto& res) {
                      res.content_type = "text/plain; version=0.0.4";
                      res.body = Metrics(*service, streams ? streams->open.load() : 0);
                    }});
  return routes;
}

nlohmann::json Describe(const std::vector<Route>& routes) {
  nlohmann::json paths = nlohmann::json::object();
  for (const Route& r : routes) {
    std::string method = r.method;
    std::transform(method.begin(), method.end(), method.begin(), ::tolower);
    nlohmann::json op{{"summary", r.summary},
                      {"responses",
                       {{"200", {{"description", "done (202: started)"}}},
                        {"400", {{"description", "a malformed body, a wrong field, a bad id"}}},
                        {"404", {{"description", "no such session, frame or job"}}}}}};
    if (!r.open) {
      op["security"] = nlohmann::json::array({{{"bearer", nlohmann::json::array()}}});
      op["responses"]["401"] = {{"description", "no or wrong bearer token"}};
      op["responses"]["403"] = {{"description", "a Host header that is not allowed"}};
    }
    if (r.changes) op["responses"]["413"] = {{"description", "the body is over the limit"}};
    op["responses"]["503"] = {{"description", "too many connections or event streams"}};
    nlohmann::json parameters = nlohmann::json::array();
    for (const char* name : {"id", "seq"}) {
      if (r.path.find(fmt::format("{{{}}}", name)) != std::string::npos)
        parameters.push_back(
            {{"name", name}, {"in", "path"}, {"required", true}, {"schema", {{"type", "string"}}}});
    }
    if (!parameters.empty()) op["parameters"] = parameters;
    paths[r.path][method] = op;
  }
  paths["/api/v1/openapi.json"]["get"] = {
      {"summary", "This document."},
      {"security", nlohmann::json::array({{{"bearer", nlohmann::json::array()}}})},
      {"responses", {{"200", {{"description", "OpenAPI 3"}}}}}};
  return {{"openapi", "3.0.3"},
          {"info", {{"title", "toiled control API"}, {"version", "1"}}},
          {"paths", paths},
          {"components",
           {{"securitySchemes", {{"bearer", {{"type", "http"}, {"scheme", "bearer"}}}}}}}};
}

// The Host header's name, without its port ("localhost:8750" -> "localhost", "[::1]:1" ->
// "::1").
std::string HostName(std::string_view host) {
  if (host.starts_with('[')) {
    const size_t end = host.find(']');
    return std::string(host.substr(1, end == std::string_view::npos ? end : end - 1));
  }
  return std::string(host.substr(0, host.find(':')));
}

// Equal in time that depends on the lengths only, not on where the first difference is.
bool SameSecret(std::string_view a, std::string_view b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (size_t i = 0; i < a.size(); ++i) diff |= a[i] ^ (i < b.size() ? b[i] : 0);
  return diff == 0;
}

// The control API over the HTTP server: the Host allowed, the token, the route, in that order.
class Api {
 public:
  Api(Service* service, const ApiOptions& options, std::string token)
      : streams_(std::make_shared<StreamCount>()),
        routes_(Routes(service, streams_)),
        document_(Describe(routes_)),
        bearer_("Bearer " + token) {
    streams_->max = options.max_event_streams;
    hosts_ = {"localhost", "127.0.0.1", "::1", options.host};
    for (const std::string& h : options.allowed_hosts) hosts_.insert(HostName(h));
  }

  void Handle(const HttpRequest& req, HttpResponse& res) const {
    const bool has_host = req.HasHeader("host");
    if (!has_host && req.version == "HTTP/1.1")
      return SendError(res, 400, "bad_request", "an HTTP/1.1 request needs its Host header");
    if (has_host && !hosts_.contains(HostName(req.Header("host"))))
      return SendError(
          res, 403, "forbidden_host",
          fmt::format("Host '{}' is not one this daemon answers to (api.allowed_hosts)",
                      req.Header("host")));
    const std::string_view path = req.path;
    const Route* route = nullptr;
    std::optional<Result<std::vector<std::string>>> params;
    std::string allowed;
    for (const Route& r : routes_) {
      auto matched = r.Match(path);
      if (!matched) continue;
      if (req.method != r.method &&
          !(req.method == "HEAD" && std::string_view(r.method) == "GET")) {
        allowed += (allowed.empty() ? "" : ", ") + std::string(r.method);
        continue;
      }
      route = &r;
      params = std::move(matched);
      break;
    }
    const bool open = route && route->open;
    if (req.reserved && !(route && route->reserved))
      return SendError(res, 503, "busy",
                       "every connection is taken: only the emergency stop is served now");
    if (!open && !SameSecret(req.Header("authorization"), bearer_)) {
      res.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"toiled\"");
      return SendError(res, 401, "unauthorized",
                       "send Authorization: Bearer TOKEN (the token is in the daemon's token "
                       "file; toile reads it)");
    }
    if (path == "/api/v1/openapi.json" && (req.method == "GET" || req.method == "HEAD"))
      return SendJson(res, 200, document_);
    if (!route && !allowed.empty()) {
      res.headers.emplace_back("Allow", allowed);
      return SendError(res, 405, "method_not_allowed",
                       fmt::format("{} is not served there (allowed: {})", req.method, allowed));
    }
    if (!route)
      return SendError(
          res, 404, "not_found",
          fmt::format("no {} {} in the API (see /api/v1/openapi.json)", req.method, req.path));
    if (!*params) return SendError(res, params->error());
    route->handler(ApiRequest{req, std::move(**params)}, res);
    if (req.method == "HEAD") {
      res.body.clear();
      res.stream = nullptr;
    }
  }

  void Refuse(const HttpRefusal& refusal, HttpResponse& res) const {
    SendError(res, refusal.status, refusal.code, refusal.message);
  }

 private:
  std::shared_ptr<StreamCount> streams_;
  std::vector<Route> routes_;
  nlohmann::json document_;
  std::string bearer_;
  std::set<std::string> hosts_;
};

HttpLimits Limits(const ApiOptions& options) {
  HttpLimits limits;
  limits.max_body = size_t(options.max_body_kb) * 1024;
  limits.max_header_bytes = size_t(options.max_header_kb) * 1024;
  limits.max_header_line = std::min<size_t>(limits.max_header_line, limits.max_header_bytes);
  limits.request_timeout = std::chrono::milliseconds(options.request_timeout_ms);
  limits.max_connections = options.max_connections;
  limits.reserved_connections = options.reserved_connections;
  return limits;
}

}  // namespace

nlohmann::json OpenApiDocument() {
  return Describe(Routes(nullptr));  // the document calls no handler
}

struct ApiServer::Impl {
  std::shared_ptr<Api> api;
  std::unique_ptr<HttpServer> server;
};

Result<std::unique_ptr<ApiServer>> ApiServer::Create(Service& service, const ApiOptions& options,
                                                     std::string token) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<ApiServer> api(new ApiServer());
  api->impl_ = std::make_unique<Impl>();
  auto handler = std::make_shared<Api>(&service, options, std::move(token));
  api->impl_->api = handler;
  api->impl_->server = std::make_unique<HttpServer>(
      Limits(options),
      [handler](const HttpRequest& req, HttpResponse& res) { handler->Handle(req, res); },
      [handler](const HttpRefusal& refusal, HttpResponse& res) { handler->Refuse(refusal, res); });
  return api;
}

Result<std::unique_ptr<ApiServer>> ApiServer::Start(Service& service, const ApiOptions& options,
                                                    std::string token) {
  TOILE_ASSIGN_OR_RETURN(std::unique_ptr<ApiServer> api,
                         Create(service, options, std::move(token)));
  if (Status listening = api->impl_->server->Start(options.host, options.port); !listening) {
    if (listening.error().code() == ErrorCode::kBusy)
      return MakeError(ErrorCode::kBusy,
                       "the API cannot listen on {}:{} (is another toiled running? set api.port)",
                       options.host, options.port);
    return std::unexpected(listening.error());
  }
  api->port_ = api->impl_->server->port();
  Logger("daemon.api")
      ->info("control API on http://{}:{}/api/v1/ (openapi.json describes it)", options.host,
             api->port_);
  return api;
}

std::string ApiServer::Exchange(std::string_view request) {
  return impl_->server->Exchange(request);
}

void ApiServer::Stop() {
  if (impl_) impl_->server->Stop();
}

ApiServer::~ApiServer() { Stop(); }

}  // namespace toile::daemon
