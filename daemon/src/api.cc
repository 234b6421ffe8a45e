// The control API over the HTTP server: the Host allowed, the token (or a signed-in browser's
// cookie), the route, in that order.
#include "toile/daemon/api.h"

#include <map>
#include <regex>
#include <set>

#include "api_parts.h"
#include "toile/core/files.h"
#include "toile/core/log.h"
#include "toile/daemon/http_server.h"

namespace toile::daemon {
namespace {

namespace fs = std::filesystem;
using api::ApiRequest;
using api::Route;
using api::SendError;
using api::SendJson;
using api::StreamCount;

// The Host header's name, without its port ("localhost:8750" -> "localhost", "[::1]:1" ->
// "::1").
std::string HostName(std::string_view host) {
  if (host.starts_with('[')) {
    const size_t end = host.find(']');
    return std::string(host.substr(1, end == std::string_view::npos ? end : end - 1));
  }
  return std::string(host.substr(0, host.find(':')));
}

// The host of an Origin header ("http://localhost:8750" -> "localhost:8750").
std::string_view OriginHost(std::string_view origin) {
  const size_t scheme = origin.find("://");
  return scheme == std::string_view::npos ? origin : origin.substr(scheme + 3);
}

// A request on a connection kept for the emergency stop that is not the stop.
void OnlyTheStop(HttpResponse& res) {
  SendError(res, 503, "busy", "every connection is taken: only the emergency stop is served now");
}

class Api {
 public:
  Api(Service* service, const ApiOptions& options, const std::string& token)
      : streams_(std::make_shared<StreamCount>()),
        cookies_(std::make_shared<api::CookieSessions>()),
        routes_(api::Routes(service, streams_, cookies_)),
        document_(api::Describe(routes_)),
        bearer_("Bearer " + token),
        web_root_(options.web_root.empty() ? DefaultWebRoot() : fs::path(options.web_root)) {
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
    if ((path == "/" || path.starts_with("/ui/")) && (req.method == "GET" || req.method == "HEAD"))
      return req.reserved ? OnlyTheStop(res) : ServeDashboard(path, req.method == "HEAD", res);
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
    if (req.reserved && !(route && route->reserved)) return OnlyTheStop(res);
    const bool bearer = api::SameSecret(req.Header("authorization"), bearer_);
    std::string cookie = api::CookieValue(req.Header("cookie"), api::CookieSessions::kName);
    if (bearer || !cookies_->Valid(cookie)) cookie.clear();
    if (!open && !bearer && cookie.empty()) {
      res.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"toiled\"");
      return SendError(res, 401, "unauthorized",
                       "send Authorization: Bearer TOKEN (the token is in the daemon's token "
                       "file; toile reads it), or sign in (POST /api/v1/sign-in) for a cookie");
    }
    // A browser's change must come from a page of this daemon's (SameSite=Strict says the same).
    if (!cookie.empty() && req.method != "GET" && req.method != "HEAD" && req.HasHeader("origin") &&
        !hosts_.contains(HostName(OriginHost(req.Header("origin")))))
      return SendError(res, 403, "forbidden_origin",
                       fmt::format("a change from the page of '{}', not one of this daemon's",
                                   req.Header("origin")));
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
    route->handler(ApiRequest{req, std::move(**params), std::move(cookie)}, res);
    if (req.method == "HEAD") {
      res.body.clear();
      res.stream = nullptr;
    }
  }

  // The dashboard's files, without the token (they hold no data: the page signs in for that):
  // / is index.html, /ui/NAME a plain file name of the web root's.
  void ServeDashboard(std::string_view path, bool head, HttpResponse& res) const {
    static const std::regex kName("[a-z0-9_-]+\\.(html|js|css|svg)");
    const std::string name = path == "/" ? "index.html" : std::string(path.substr(4));
    std::smatch m;
    if (!std::regex_match(name, m, kName))
      return SendError(res, 404, "not_found", "no such file of the dashboard");
    auto text = ReadFileText(web_root_ / name);
    if (!text)
      return SendError(res, 404, "not_found",
                       fmt::format("the dashboard has no {} (api.web_root)", name));
    static const std::map<std::string, std::string> kTypes = {
        {"html", "text/html; charset=utf-8"},
        {"js", "text/javascript; charset=utf-8"},
        {"css", "text/css; charset=utf-8"},
        {"svg", "image/svg+xml"}};
    res.status = 200;
    res.content_type = kTypes.at(m[1].str());
    res.headers.emplace_back("Cache-Control", "no-cache");
    res.headers.emplace_back("X-Frame-Options", "DENY");
    res.headers.emplace_back("Content-Security-Policy",
                             "default-src 'self'; img-src 'self' blob: data:; frame-ancestors "
                             "'none'");
    if (!head) res.body = std::move(*text);
  }

  void Refuse(const HttpRefusal& refusal, HttpResponse& res) const {
    SendError(res, refusal.status, refusal.code, refusal.message);
  }

 private:
  std::shared_ptr<StreamCount> streams_;
  std::shared_ptr<api::CookieSessions> cookies_;
  std::vector<Route> routes_;
  nlohmann::json document_;
  std::string bearer_;
  fs::path web_root_;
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
  return api::Describe(api::Routes(nullptr));  // the document calls no handler
}

struct ApiServer::Impl {
  std::shared_ptr<Api> api;
  std::unique_ptr<HttpServer> server;
};

Result<std::unique_ptr<ApiServer>> ApiServer::Create(Service& service, const ApiOptions& options,
                                                     const std::string& token) {
  TOILE_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<ApiServer> api(new ApiServer());
  api->impl_ = std::make_unique<Impl>();
  auto handler = std::make_shared<Api>(&service, options, token);
  api->impl_->api = handler;
  api->impl_->server = std::make_unique<HttpServer>(
      Limits(options),
      [handler](const HttpRequest& req, HttpResponse& res) { handler->Handle(req, res); },
      [handler](const HttpRefusal& refusal, HttpResponse& res) { handler->Refuse(refusal, res); });
  return api;
}

Result<std::unique_ptr<ApiServer>> ApiServer::Start(Service& service, const ApiOptions& options,
                                                    const std::string& token) {
  TOILE_ASSIGN_OR_RETURN(std::unique_ptr<ApiServer> api, Create(service, options, token));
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
