// The HTTP/1.1 server under toiled's control API, written for a daemon that drives motors: every
// limit holds before anything is authenticated, and no byte a client sends can end the process.
// - The request line, each header line, the number of headers and their total bytes are capped
//   while they are read (414, 431), the body by its declared or chunked length (413); a
//   compressed body is refused (415), so nothing is inflated.
// - A whole request (head and body) must arrive within a deadline (408): a client that sends a
//   byte a second holds its connection for that long, not forever.
// - Connections are capped (503 beyond); a few more are kept for the emergency stop, whose
//   connections are served even when every other one is taken.
// - Each connection has a thread of its own, so no slow or streaming client delays another.
// - One request per connection (`Connection: close`); a streamed reply is chunked.
// - A handler that throws is answered 500; nothing it throws leaves the connection's thread.
#pragma once

#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "toile/core/error.h"

namespace toile::daemon {

struct HttpLimits {
  size_t max_request_line = 8192;                    // bytes of the request line (414 beyond)
  size_t max_header_line = 8192;                     // bytes of one header line (431 beyond)
  size_t max_headers = 64;                           // header lines (431 beyond)
  size_t max_header_bytes = 32768;                   // the whole head (431 beyond)
  size_t max_body = 65536;                           // bytes of a body, chunked or not (413 beyond)
  std::chrono::milliseconds request_timeout{10000};  // the head and body within (408)
  std::chrono::milliseconds write_timeout{10000};    // each write of the reply
  int max_connections = 64;                          // served at once; beyond them 503 ...
  int reserved_connections = 4;  // ... but for these, which serve only the reserved routes
};

struct HttpRequest {
  std::string method;
  std::string target;   // as sent: path and query, percent-encoded
  std::string path;     // the target's path, still encoded (routes split it at '/')
  std::string version;  // HTTP/1.0 or HTTP/1.1
  std::vector<std::pair<std::string, std::string>> headers;  // names in lower case
  std::map<std::string, std::string> query;                  // decoded
  std::string body;
  bool reserved = false;  // came on a connection kept for the emergency stop

  // The value of header `name` (lower case); empty when absent.
  std::string Header(std::string_view name) const;
  bool HasHeader(std::string_view name) const;
};

// A reply. `stream`, when set, is called after the head is sent until it returns false; each
// call sends what it has through `send`, which returns false once the client has gone.
struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  std::function<bool(const std::function<bool(std::string_view)>& send)> stream;
};

// A refusal found while reading a request: its status, a code word and a message.
struct HttpRefusal {
  int status = 400;
  std::string code, message;
};

// %XX decoded ('+' kept); nullopt for a malformed escape.
std::optional<std::string> PercentDecode(std::string_view text);

// Parses a request head (the request line and headers, without the blank line) within `limits`.
std::expected<HttpRequest, HttpRefusal> ParseRequestHead(std::string_view head,
                                                         const HttpLimits& limits);

// The reason phrase of a status ("Not Found").
std::string_view StatusText(int status);

class HttpServer {
 public:
  // Makes the reply; `request.reserved` says it came on a reserved connection. A refusal found
  // while reading the request is passed as a request-less reply to `refuse`.
  using Handler = std::function<void(const HttpRequest&, HttpResponse&)>;
  using Refuse = std::function<void(const HttpRefusal&, HttpResponse&)>;

  HttpServer(HttpLimits limits, Handler handler, Refuse refuse);
  ~HttpServer();  // Stop()
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds host:port (port 0: any free one) and serves on a thread of its own.
  Status Start(const std::string& host, int port);
  int port() const { return port_; }
  // Closes the listener and every connection (streams end), and waits for their threads.
  void Stop();
  // Connections being served now.
  int connections() const;

  // One exchange over memory, as a connection would have it: the bytes a client sent, and the
  // bytes the server would answer (a streamed body is not run). For fuzzing and tests.
  std::string Exchange(std::string_view sent, bool reserved = false);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
};

}  // namespace toile::daemon
