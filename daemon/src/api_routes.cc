// The API's routes: what each does, its reply, and the OpenAPI document made from them.
#include <charconv>
#include <set>

#include "api_parts.h"
#include "toile/core/files.h"

namespace toile::daemon::api {
namespace {

namespace fs = std::filesystem;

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

}  // namespace

void SendJson(HttpResponse& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.content_type = "application/json";
  res.body = Dump(body);
}

// An error reply names the thing, but no file of this machine.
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

void SendError(HttpResponse& res, int status, std::string_view code, std::string_view message) {
  SendJson(res, status, {{"error", {{"status", status}, {"code", code}, {"message", message}}}});
}

void SendError(HttpResponse& res, const Error& error) {
  std::string code(ToString(error.code()));
  std::replace(code.begin(), code.end(), ' ', '_');
  SendError(res, HttpStatus(error.code()), code, WithoutPaths(error.message()));
}

std::optional<Result<std::vector<std::string>>> Route::Match(std::string_view sent) const {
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

namespace {

void Reply(HttpResponse& res, const Result<nlohmann::json>& result, int status = 200) {
  if (result)
    SendJson(res, status, *result);
  else
    SendError(res, result.error());
}

// 202 with {key: what was started}, or the error.
template <typename T>
void Started(HttpResponse& res, std::string_view key, const Result<T>& started) {
  if (started)
    SendJson(res, 202, {{key, *started}});
  else
    SendError(res, started.error());
}

void Done(HttpResponse& res, const Status& status, const nlohmann::json& ok) {
  if (status)
    SendJson(res, 200, ok);
  else
    SendError(res, status.error());
}

// A browser's sign-in and sign-out: the token exchanged for a session cookie.
void AddSignInRoutes(std::vector<Route>& routes, const std::shared_ptr<CookieSessions>& cookies) {
  routes.push_back(
      {"POST", "/api/v1/sign-in",
       "A browser's sign-in: sent with Authorization: Bearer TOKEN, answered with the session "
       "cookie (HttpOnly, SameSite=Strict, 12 h) that the page's requests and event stream "
       "carry instead.",
       true, [cookies](const auto& req, auto& res) {
         if (!req.cookie.empty())
           return SendError(res, 403, "forbidden", "sign in with the token, not with a cookie");
         auto value = cookies->Open();
         if (!value) return SendError(res, value.error());
         res.headers.emplace_back(
             "Set-Cookie", fmt::format("{}={}; HttpOnly; SameSite=Strict; Path=/; Max-Age={}",
                                       CookieSessions::kName, *value,
                                       std::chrono::seconds(CookieSessions::kLifetime).count()));
         SendJson(res, 200, {{"signed_in", true}, {"hours", CookieSessions::kLifetime.count()}});
       }});
  routes.push_back({"POST", "/api/v1/sign-out",
                    "Ends the browser's session: its cookie no longer lets anything in.", true,
                    [cookies](const auto& req, auto& res) {
                      if (!req.cookie.empty()) cookies->Close(req.cookie);
                      res.headers.emplace_back(
                          "Set-Cookie", fmt::format("{}=; HttpOnly; SameSite=Strict; Path=/; "
                                                    "Max-Age=0",
                                                    CookieSessions::kName));
                      SendJson(res, 200, {{"signed_in", false}});
                    }});
}

// Health, the daemon's state, its devices, a new scan.
void AddRigRoutes(std::vector<Route>& routes, Service* service) {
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
       true, [service](const auto& req, auto& res) {
         auto result = [&]() -> Result<nlohmann::json> {
           TOILE_ASSIGN_OR_RETURN(nlohmann::json body, Body(req, {"plan", "session"}));
           TOILE_ASSIGN_OR_RETURN(std::string name, StringField(body, "plan", "standard"));
           TOILE_ASSIGN_OR_RETURN(std::string session, StringField(body, "session", ""));
           if (auto plan = acquisition::FindPlan(name); !plan)
             return std::unexpected(plan.error().WithContext("field 'plan'"));
           TOILE_ASSIGN_OR_RETURN(std::string started, service->StartScan(name, session));
           return nlohmann::json{{"session", started}};
         }();
         Reply(res, result, 202);
       }});
}

// The sessions: listed, one, its frames, pausing, resuming, aborting, resuming after a crash,
// processing.
void AddSessionRoutes(std::vector<Route>& routes, Service* service) {
  routes.push_back({"GET", "/api/v1/sessions",
                    "Every session under the storage root with its state.", false,
                    [service](const auto&, auto& res) { Reply(res, service->Sessions()); }});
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
  routes.push_back(
      {"GET", "/api/v1/sessions/{id}", "One session: state, plan, events, products.", false,
       [service](const auto& req, auto& res) { Reply(res, service->Session(req.params[0])); }});
  for (const char* action : {"pause", "resume", "abort"}) {
    routes.push_back({"POST", fmt::format("/api/v1/sessions/{{id}}/{}", action),
                      fmt::format("{} the session scanning (between two frames).", action), true,
                      [service, action = std::string(action)](const auto& req, auto& res) {
                        const std::string& session = req.params[0];
                        const Status status = action == "pause"    ? service->Pause(session)
                                              : action == "resume" ? service->Resume(session)
                                                                   : service->Abort(session);
                        Done(res, status, {{"session", session}, {"requested", action}});
                      }});
  }
  routes.push_back(
      {"POST", "/api/v1/sessions/{id}/continue",
       "The operator has placed the target the plan asks for. Body: {\"kind\": board|sphere|"
       "white_target|probe_sphere|ball_bar|flat, \"index\": n}, as the operator event and the "
       "status give them; 400 when that placement is not the one waiting.",
       true, [service](const auto& req, auto& res) {
         const std::string& session = req.params[0];
         auto status = [&]() -> Status {
           TOILE_ASSIGN_OR_RETURN(nlohmann::json body, Body(req, {"kind", "index"}));
           TOILE_ASSIGN_OR_RETURN(std::string kind, StringField(body, "kind", ""));
           const nlohmann::json& index = body.contains("index") ? body["index"] : nlohmann::json();
           if (kind.empty() || !index.is_number_integer() || index.get<int64_t>() < 0 ||
               index.get<int64_t>() > 1'000'000)
             return MakeError(ErrorCode::kInvalidArgument,
                              "fields 'kind' (a string) and 'index' (an integer from 0) are "
                              "required");
           return service->Continue(session, kind, int(index.get<int64_t>()));
         }();
         Done(res, status, {{"session", session}, {"requested", "continue"}});
       }});
  routes.push_back({"POST", "/api/v1/sessions/{id}/resume-interrupted",
                    "Continues an interrupted session after its last complete event.", true,
                    [service](const auto& req, auto& res) {
                      Started(res, "session", service->ResumeInterrupted(req.params[0]));
                    }});
  routes.push_back({"POST", "/api/v1/sessions/{id}/process",
                    "Processes a complete session into its products (a job).", true,
                    [service](const auto& req, auto& res) {
                      Started(res, "job", service->Process(req.params[0]));
                    }});
}

// The processing jobs: listed, cancelled.
void AddJobRoutes(std::vector<Route>& routes, Service* service) {
  routes.push_back({"GET", "/api/v1/jobs", "The processing jobs.", false,
                    [service](const auto&, auto& res) { SendJson(res, 200, service->Jobs()); }});
  routes.push_back(
      {"DELETE", "/api/v1/jobs/{id}",
       "Cancels a processing job (queued: at once; running: at its next check).", true,
       [service](const auto& req, auto& res) {
         auto job = Number(req.params[0], "job");
         if (!job) return SendError(res, job.error());
         Done(res, service->jobs().Cancel(*job), {{"job", *job}, {"requested", "cancel"}});
       }});
}

// The emergency stop, the event stream and the metrics.
void AddStopAndStreamRoutes(std::vector<Route>& routes, Service* service,
                            const std::shared_ptr<StreamCount>& streams) {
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
}

}  // namespace

std::vector<Route> Routes(Service* service, const std::shared_ptr<StreamCount>& streams,
                          const std::shared_ptr<CookieSessions>& cookies) {
  std::vector<Route> routes;
  AddSignInRoutes(routes, cookies);
  AddRigRoutes(routes, service);
  AddSessionRoutes(routes, service);
  AddJobRoutes(routes, service);
  AddStopAndStreamRoutes(routes, service, streams);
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

}  // namespace toile::daemon::api
