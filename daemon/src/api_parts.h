// The control API's parts, shared by its files: the replies, the routes and their table, the
// metrics. Only daemon/src/api*.cc include it.
#pragma once

#include <atomic>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "toile/daemon/http_server.h"
#include "toile/daemon/service.h"

namespace toile::daemon::api {

void SendJson(HttpResponse& res, int status, const nlohmann::json& body);
// A refusal the API words itself (it may quote what the client sent).
void SendError(HttpResponse& res, int status, std::string_view code, std::string_view message);
// An error from the daemon's own work: its status from its code, its message without the
// machine's paths.
void SendError(HttpResponse& res, const Error& error);
// Every absolute path in `message` cut to its last component ("/var/lib/toile/x/journal.jsonl"
// -> "journal.jsonl").
std::string WithoutPaths(std::string_view message);

// A request as a route sees it: the HTTP request and the route's decoded path parameters.
struct ApiRequest {
  const HttpRequest& http;
  std::vector<std::string> params;
};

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
  std::optional<Result<std::vector<std::string>>> Match(std::string_view sent) const;
};

// How many event streams are open; a stream holds one share while its reply lives.
struct StreamCount {
  std::atomic<int> open{0};
  int max = 0;
};

// Every route of the API. `service` may be null for the document (no handler is called);
// `streams` counts the event streams open.
std::vector<Route> Routes(Service* service, const std::shared_ptr<StreamCount>& streams = nullptr);
// The OpenAPI 3 document of `routes`.
nlohmann::json Describe(const std::vector<Route>& routes);
// The Prometheus text of the service's counters.
std::string Metrics(const Service& service, int event_streams);
// Equal in time that depends on the lengths only, not on where the first difference is.
bool SameSecret(std::string_view a, std::string_view b);

}  // namespace toile::daemon::api
