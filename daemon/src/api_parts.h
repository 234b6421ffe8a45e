// The control API's parts, shared by its files: the replies, the routes and their table, the
// metrics, the browsers' sign-in. Only daemon/src/api*.cc include it.
#pragma once

#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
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
  std::string cookie = {};  // the signed-in browser's session, when the request was let in by it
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

// A browser's sign-in: the token, sent once with Authorization, is exchanged for a session
// cookie (HttpOnly, SameSite=Strict) that the page's requests and its event stream carry. At
// most kMax sessions at once (the oldest is dropped), each for kLifetime.
class CookieSessions {
 public:
  static constexpr std::string_view kName = "toile_session";
  static constexpr std::chrono::hours kLifetime{12};
  static constexpr size_t kMax = 64;
  // A new session's value (32 random bytes, hex).
  Result<std::string> Open();
  bool Valid(std::string_view value) const;
  void Close(std::string_view value);

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::chrono::steady_clock::time_point, std::less<>> opened_;
};
// The value of cookie `name` in a Cookie header ("a=1; toile_session=X"); empty when absent.
std::string CookieValue(std::string_view header, std::string_view name);
// 32 random bytes from /dev/urandom, in hex.
Result<std::string> RandomSecret();

// Every route of the API. `service` may be null for the document (no handler is called);
// `streams` counts the event streams open, `cookies` holds the browsers' sessions.
std::vector<Route> Routes(Service* service, const std::shared_ptr<StreamCount>& streams = nullptr,
                          const std::shared_ptr<CookieSessions>& cookies = nullptr);
// The OpenAPI 3 document of `routes`.
nlohmann::json Describe(const std::vector<Route>& routes);
// The Prometheus text of the service's counters.
std::string Metrics(const Service& service, int event_streams);
// Equal in time that depends on the lengths only, not on where the first difference is.
bool SameSecret(std::string_view a, std::string_view b);

}  // namespace toile::daemon::api
