#include "toile/daemon/api.h"

#include <fcntl.h>
#include <httplib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <set>

#include "toile/core/files.h"
#include "toile/core/log.h"

namespace toile::daemon {

namespace fs = std::filesystem;

Result<std::string> LoadOrCreateToken(const fs::path& file) {
  struct stat st {};
  if (stat(file.c_str(), &st) == 0) {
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
  const int fd = open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0)
    return MakeError(ErrorCode::kIo, "cannot create the API token file '{}': {}", file.string(),
                     std::strerror(errno));
  const std::string line = token + "\n";
  const bool written =
      write(fd, line.data(), line.size()) == ssize_t(line.size()) && fsync(fd) == 0;
  close(fd);
  if (!written)
    return MakeError(ErrorCode::kIo, "cannot write the API token file '{}'", file.string());
  Logger("api")->info("made the API token in {}", file.string());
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

void SendJson(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_content(body.dump(2) + "\n", "application/json");
}

void SendError(httplib::Response& res, int status, std::string_view code, std::string message) {
  SendJson(res, status, {{"error", {{"status", status}, {"code", code}, {"message", message}}}});
}

void SendError(httplib::Response& res, const Error& error) {
  std::string code(ToString(error.code()));
  std::replace(code.begin(), code.end(), ' ', '_');
  SendError(res, HttpStatus(error.code()), code, error.message());
}

// The request's JSON object, with only the fields `allowed`.
Result<nlohmann::json> Body(const httplib::Request& req, const std::set<std::string>& allowed) {
  if (req.body.empty()) return nlohmann::json::object();
  nlohmann::json body;
  try {
    body = nlohmann::json::parse(req.body);
  } catch (const nlohmann::json::parse_error& e) {
    return MakeError(ErrorCode::kParse, "the request body is not JSON: {}", e.what());
  }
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

using Handler = std::function<void(const httplib::Request&, httplib::Response&)>;

struct Route {
  const char* method;
  std::string pattern;  // a regular expression on the path
  std::string path;     // the OpenAPI path
  std::string summary;
  bool mutating = false;  // needs the bearer token
  Handler handler;
};

std::string Metrics(const Service& service) {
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
  return out;
}

std::vector<Route> Routes(Service* service) {
  // Any text, validated by the service: "../x" or "/etc" (decoded from %2F) is a 400, not a 404.
  const std::string id = "(.+)";
  auto reply = [](httplib::Response& res, const Result<nlohmann::json>& result, int status = 200) {
    if (result)
      SendJson(res, status, *result);
    else
      SendError(res, result.error());
  };
  auto done = [](httplib::Response& res, const Status& status, nlohmann::json ok) {
    if (status)
      SendJson(res, 200, ok);
    else
      SendError(res, status.error());
  };
  std::vector<Route> routes;
  routes.push_back({"GET", "/api/v1/status", "/api/v1/status",
                    "The daemon's state: idle, scanning or paused, the session and its progress.",
                    false,
                    [service](const auto&, auto& res) { SendJson(res, 200, service->Status()); }});
  routes.push_back({"GET", "/api/v1/devices", "/api/v1/devices",
                    "The rig's devices and their configuration sections.", false,
                    [service](const auto&, auto& res) { SendJson(res, 200, service->Devices()); }});
  routes.push_back(
      {"POST", "/api/v1/scans", "/api/v1/scans",
       "Starts a scan. Body: {\"plan\": standard|geometry|reflectance|calibration|arm|radiometry, "
       "\"session\": id (optional)}. 202 with the session's id; 409 while another scan runs.",
       true, [service, reply](const auto& req, auto& res) {
         auto result = [&]() -> Result<nlohmann::json> {
           TOILE_ASSIGN_OR_RETURN(nlohmann::json body, Body(req, {"plan", "session"}));
           TOILE_ASSIGN_OR_RETURN(std::string name, StringField(body, "plan", "standard"));
           TOILE_ASSIGN_OR_RETURN(std::string session, StringField(body, "session", ""));
           auto plan = EnumFromString<Plan>(name == "standard" ? "geometry+reflectance" : name);
           if (!plan)
             return MakeError(ErrorCode::kInvalidArgument,
                              "field 'plan': '{}' is not standard, geometry, reflectance, "
                              "calibration, arm or radiometry",
                              name);
           TOILE_ASSIGN_OR_RETURN(std::string started, service->StartScan(*plan, session));
           return nlohmann::json{{"session", started}};
         }();
         reply(res, result, 202);
       }});
  routes.push_back({"GET", "/api/v1/sessions", "/api/v1/sessions",
                    "Every session under the storage root with its state.", false,
                    [service, reply](const auto&, auto& res) { reply(res, service->Sessions()); }});
  routes.push_back(
      {"GET", "/api/v1/sessions/" + id + "/frames/" + id, "/api/v1/sessions/{id}/frames/{seq}",
       "The frame file of event seq (PNG or TIFF, as recorded).", false,
       [service](const auto& req, auto& res) {
         auto path = [&]() -> Result<fs::path> {
           TOILE_ASSIGN_OR_RETURN(uint64_t seq, Number(req.matches[2], "frame"));
           return service->FramePath(req.matches[1], seq);
         }();
         if (!path) return SendError(res, path.error());
         auto bytes = ReadFileText(*path);
         if (!bytes) return SendError(res, bytes.error());
         res.set_content(*bytes, path->extension() == ".png" ? "image/png" : "image/tiff");
       }});
  routes.push_back({"GET", "/api/v1/sessions/" + id, "/api/v1/sessions/{id}",
                    "One session: state, plan, events, products.", false,
                    [service, reply](const auto& req, auto& res) {
                      reply(res, service->Session(req.matches[1]));
                    }});
  for (const char* action : {"pause", "resume", "abort"}) {
    routes.push_back({"POST", "/api/v1/sessions/" + id + "/" + action,
                      fmt::format("/api/v1/sessions/{{id}}/{}", action),
                      fmt::format("{} the session scanning (between two frames).", action), true,
                      [service, done, action = std::string(action)](const auto& req, auto& res) {
                        const std::string session = req.matches[1];
                        const Status status = action == "pause"    ? service->Pause(session)
                                              : action == "resume" ? service->Resume(session)
                                                                   : service->Abort(session);
                        done(res, status, {{"session", session}, {"requested", action}});
                      }});
  }
  routes.push_back({"POST", "/api/v1/sessions/" + id + "/resume-interrupted",
                    "/api/v1/sessions/{id}/resume-interrupted",
                    "Continues an interrupted session after its last complete event.", true,
                    [service, reply](const auto& req, auto& res) {
                      auto resumed = service->ResumeInterrupted(req.matches[1]);
                      reply(res,
                            resumed ? Result<nlohmann::json>(nlohmann::json{{"session", *resumed}})
                                    : std::unexpected(resumed.error()),
                            202);
                    }});
  routes.push_back({"POST", "/api/v1/sessions/" + id + "/process", "/api/v1/sessions/{id}/process",
                    "Processes a complete session into its products (a job).", true,
                    [service, reply](const auto& req, auto& res) {
                      auto job = service->Process(req.matches[1]);
                      reply(res,
                            job ? Result<nlohmann::json>(nlohmann::json{{"job", *job}})
                                : std::unexpected(job.error()),
                            202);
                    }});
  routes.push_back({"GET", "/api/v1/jobs", "/api/v1/jobs", "The processing jobs.", false,
                    [service](const auto&, auto& res) { SendJson(res, 200, service->Jobs()); }});
  routes.push_back(
      {"DELETE", "/api/v1/jobs/" + id, "/api/v1/jobs/{id}",
       "Cancels a processing job (queued: at once; running: at its next check).", true,
       [service, done](const auto& req, auto& res) {
         auto job = Number(req.matches[1], "job");
         if (!job) return SendError(res, job.error());
         done(res, service->jobs().Cancel(*job), {{"job", *job}, {"requested", "cancel"}});
       }});
  routes.push_back({"POST", "/api/v1/estop", "/api/v1/estop",
                    "Emergency stop: the arm halted, the lamp off, the projector black, the scan "
                    "aborted.",
                    true, [service, done](const auto&, auto& res) {
                      done(res, service->EmergencyStop(), {{"stopped", true}});
                    }});
  routes.push_back(
      {"GET", "/api/v1/events", "/api/v1/events",
       "Server-sent events: every step of a scan and every change of a session's or a job's "
       "state, in order. ?after=ID (or Last-Event-ID) resumes after the last one seen.",
       false, [service](const auto& req, auto& res) {
         uint64_t after = service->events().last();
         const std::string from = req.has_param("after") ? req.get_param_value("after")
                                  : req.has_header("Last-Event-ID")
                                      ? req.get_header_value("Last-Event-ID")
                                      : "";
         if (!from.empty()) {
           auto n = Number(from, "after");
           if (!n) return SendError(res, n.error());
           after = *n;
         }
         res.set_header("Cache-Control", "no-cache");
         auto cursor = std::make_shared<uint64_t>(after);
         res.set_chunked_content_provider(
             "text/event-stream", [service, cursor](size_t, httplib::DataSink& sink) {
               if (service->events().closed()) {
                 sink.done();
                 return true;
               }
               const auto events = service->events().Since(*cursor, std::chrono::seconds(1));
               std::string out;
               for (const Event& e : events) {
                 out += fmt::format("id: {}\nevent: {}\ndata: {}\n\n", e.id, e.type, e.data.dump());
                 *cursor = e.id;
               }
               if (out.empty()) out = ": keep-alive\n\n";
               return sink.write(out.data(), out.size());
             });
       }});
  routes.push_back({"GET", "/metrics", "/metrics", "Prometheus metrics (text format).", false,
                    [service](const auto&, auto& res) {
                      res.set_content(Metrics(*service), "text/plain; version=0.0.4");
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
    if (r.mutating) {
      op["security"] = nlohmann::json::array({{{"bearer", nlohmann::json::array()}}});
      op["responses"]["401"] = {{"description", "no or wrong bearer token"}};
      op["responses"]["413"] = {{"description", "the body is over the limit"}};
    }
    nlohmann::json parameters = nlohmann::json::array();
    for (const char* name : {"id", "seq"}) {
      if (r.path.find(fmt::format("{{{}}}", name)) != std::string::npos)
        parameters.push_back(
            {{"name", name}, {"in", "path"}, {"required", true}, {"schema", {{"type", "string"}}}});
    }
    if (!parameters.empty()) op["parameters"] = parameters;
    paths[r.path][method] = op;
  }
  paths["/api/v1/openapi.json"]["get"] = {{"summary", "This document."},
                                          {"responses", {{"200", {{"description", "OpenAPI 3"}}}}}};
  return {{"openapi", "3.0.3"},
          {"info", {{"title", "toiled control API"}, {"version", "1"}}},
          {"paths", paths},
          {"components",
           {{"securitySchemes", {{"bearer", {{"type", "http"}, {"scheme", "bearer"}}}}}}}};
}

}  // namespace

nlohmann::json OpenApiDocument() {
  return Describe(Routes(nullptr));  // the document calls no handler
}

struct ApiServer::Impl {
  httplib::Server server;
  std::jthread thread;
};

Result<std::unique_ptr<ApiServer>> ApiServer::Start(Service& service, const ApiOptions& options,
                                                    std::string token) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<ApiServer> api(new ApiServer());
  api->impl_ = std::make_unique<Impl>();
  httplib::Server& server = api->impl_->server;
  const size_t limit = size_t(options.max_body_kb) * 1024;
  server.set_payload_max_length(limit);
  auto routes = std::make_shared<std::vector<Route>>(Routes(&service));
  const nlohmann::json document = Describe(*routes);
  const std::string bearer = "Bearer " + token;
  server.set_pre_routing_handler([routes, bearer](const httplib::Request& req,
                                                  httplib::Response& res) {
    if (req.method == "GET" || req.method == "HEAD")
      return httplib::Server::HandlerResponse::Unhandled;
    if (req.get_header_value("Authorization") != bearer) {
      res.set_header("WWW-Authenticate", "Bearer realm=\"toiled\"");
      SendError(res, 401, "unauthorized",
                "this request changes the rig: send Authorization: Bearer TOKEN (the token is in "
                "the daemon's token file; toile reads it)");
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  server.set_error_handler(httplib::Server::HandlerWithResponse(
      [limit](const httplib::Request& req, httplib::Response& res) {
        if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
        if (res.status == 413)
          SendError(res, 413, "too_large", fmt::format("the request body is over {} bytes", limit));
        else if (res.status == 404)
          SendError(
              res, 404, "not_found",
              fmt::format("no {} {} in the API (see /api/v1/openapi.json)", req.method, req.path));
        else if (res.status == 400)
          SendError(res, 400, "bad_request",
                    "a malformed HTTP request (a POST needs its Content-Length, 0 for no body)");
        else
          SendError(res, res.status, "error", fmt::format("HTTP {}", res.status));
        return httplib::Server::HandlerResponse::Handled;
      }));
  for (const Route& r : *routes) {
    const std::string method = r.method;
    if (method == "GET") server.Get(r.pattern, r.handler);
    if (method == "POST") server.Post(r.pattern, r.handler);
    if (method == "DELETE") server.Delete(r.pattern, r.handler);
  }
  server.Get("/api/v1/openapi.json",
             [document](const auto&, auto& res) { SendJson(res, 200, document); });
  int port = options.port;
  if (port == 0) {
    port = server.bind_to_any_port(options.host);
    if (port < 0)
      return MakeError(ErrorCode::kIo, "the API cannot listen on {} (any port)", options.host);
  } else if (!server.bind_to_port(options.host, port)) {
    return MakeError(ErrorCode::kBusy,
                     "the API cannot listen on {}:{} (is another toiled running? set api.port)",
                     options.host, port);
  }
  api->port_ = port;
  api->impl_->thread = std::jthread([&server] { server.listen_after_bind(); });
  Logger("api")->info("control API on http://{}:{}/api/v1/ (openapi.json describes it)",
                      options.host, port);
  return api;
}

void ApiServer::Stop() {
  if (!impl_) return;
  impl_->server.stop();
  if (impl_->thread.joinable()) impl_->thread.join();
}

ApiServer::~ApiServer() { Stop(); }

}  // namespace toile::daemon
