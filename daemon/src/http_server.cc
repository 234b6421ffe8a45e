#include "toile/daemon/http_server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <condition_variable>
#include <cstring>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "toile/core/log.h"

namespace toile::daemon {

namespace {

using Clock = std::chrono::steady_clock;

std::string Lower(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view Trim(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t' || text.back() == '\r'))
    text.remove_suffix(1);
  return text;
}

bool IsToken(std::string_view text) {
  static constexpr std::string_view kSeparators = "()<>@,;:\\\"/[]?={} \t";
  return !text.empty() && std::all_of(text.begin(), text.end(), [](char c) {
    const auto u = static_cast<unsigned char>(c);
    return u > 32 && u < 127 && kSeparators.find(c) == std::string_view::npos;
  });
}

std::unexpected<HttpRefusal> Refusal(int status, std::string code, std::string message) {
  return std::unexpected(HttpRefusal{status, std::move(code), std::move(message)});
}

// Where the bytes of one connection come from and go to: a socket, or memory (Exchange).
class Stream {
 public:
  virtual ~Stream() = default;
  // Up to `size` bytes by `deadline`: > 0 read, 0 the peer closed, -1 the deadline passed or
  // the connection broke.
  virtual ssize_t Read(char* data, size_t size, Clock::time_point deadline) = 0;
  virtual bool Write(std::string_view data) = 0;
};

class SocketStream : public Stream {
 public:
  SocketStream(int fd, std::chrono::milliseconds write_timeout)
      : fd_(fd), write_timeout_(write_timeout) {}
  ssize_t Read(char* data, size_t size, Clock::time_point deadline) override {
    for (;;) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) return -1;
      pollfd p{fd_, POLLIN, 0};
      const int ready = poll(&p, 1, static_cast<int>(std::min<int64_t>(left, 1000)));
      if (ready < 0 && errno != EINTR) return -1;
      if (ready <= 0) continue;
      const ssize_t n = recv(fd_, data, size, 0);
      if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      return n < 0 ? -1 : n;
    }
  }
  bool Write(std::string_view data) override {
    const auto deadline = Clock::now() + write_timeout_;
    while (!data.empty()) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) return false;
      pollfd p{fd_, POLLOUT, 0};
      const int ready = poll(&p, 1, static_cast<int>(left));
      if (ready < 0 && errno != EINTR) return false;
      if (ready <= 0) continue;
      if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) return false;
      const ssize_t n = send(fd_, data.data(), data.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      if (n <= 0) return false;
      data.remove_prefix(size_t(n));
    }
    return true;
  }

 private:
  int fd_;
  std::chrono::milliseconds write_timeout_;
};

class MemoryStream : public Stream {
 public:
  explicit MemoryStream(std::string_view in) : in_(in) {}
  ssize_t Read(char* data, size_t size, Clock::time_point) override {
    const size_t n = std::min(size, in_.size());
    std::memcpy(data, in_.data(), n);
    in_.remove_prefix(n);
    return ssize_t(n);
  }
  bool Write(std::string_view data) override {
    out_ += data;
    return true;
  }
  std::string& out() { return out_; }

 private:
  std::string_view in_;
  std::string out_;
};

// Reads a request's head and body off `stream` within the limits and the deadline.
class RequestReader {
 public:
  RequestReader(Stream& stream, const HttpLimits& limits, Clock::time_point deadline)
      : stream_(stream), limits_(limits), deadline_(deadline) {}

  std::expected<HttpRequest, HttpRefusal> Read() {
    std::string head;
    if (auto read = ReadHead(head); !read) return std::unexpected(read.error());
    auto request = ParseRequestHead(head, limits_);
    if (!request) return request;
    if (auto body = ReadBody(*request); !body) return std::unexpected(body.error());
    return request;
  }

  // Set once the client has gone or sent nothing: no reply is owed.
  bool silent() const { return silent_; }

 private:
  // More bytes into buffered_; a refusal when the deadline passes or the client leaves.
  std::expected<void, HttpRefusal> Fill() {
    char chunk[4096];
    const ssize_t n = stream_.Read(chunk, sizeof chunk, deadline_);
    if (n > 0) {
      buffered_.append(chunk, size_t(n));
      return {};
    }
    if (n == 0 && buffered_.empty() && !started_) silent_ = true;
    if (n == 0) return Refusal(400, "bad_request", "the connection closed mid-request");
    return Refusal(
        408, "request_timeout",
        fmt::format("the request did not arrive within {} ms", limits_.request_timeout.count()));
  }

  std::expected<void, HttpRefusal> ReadHead(std::string& head) {
    size_t head_start = 0, line_start = 0, scanned = 0, lines = 0;
    for (;;) {
      for (; scanned < buffered_.size(); ++scanned) {
        if (buffered_[scanned] != '\n') continue;
        const size_t length = scanned - line_start;
        if (length == 0 || (length == 1 && buffered_[line_start] == '\r')) {
          if (lines == 0) {  // blank lines before a request are allowed (RFC 9112 2.2)
            head_start = line_start = scanned + 1;
            continue;
          }
          head = buffered_.substr(head_start, line_start - head_start);
          buffered_.erase(0, scanned + 1);
          return {};
        }
        ++lines;
        line_start = scanned + 1;
        if (lines > limits_.max_headers + 1)
          return Refusal(431, "headers_too_large",
                         fmt::format("more than {} header lines", limits_.max_headers));
      }
      started_ = started_ || !buffered_.empty();
      const size_t open_line = buffered_.size() - line_start;
      if (lines == 0 && open_line > limits_.max_request_line)
        return Refusal(414, "uri_too_long",
                       fmt::format("the request line is over {} bytes", limits_.max_request_line));
      if (lines > 0 && open_line > limits_.max_header_line)
        return Refusal(431, "headers_too_large",
                       fmt::format("a header line is over {} bytes", limits_.max_header_line));
      if (buffered_.size() > limits_.max_header_bytes + limits_.max_request_line)
        return Refusal(431, "headers_too_large",
                       fmt::format("the headers are over {} bytes", limits_.max_header_bytes));
      if (auto more = Fill(); !more) return more;
    }
  }

  // Exactly `size` more bytes of body into `body`.
  std::expected<void, HttpRefusal> Take(size_t size, std::string& body) {
    while (buffered_.size() < size)
      if (auto more = Fill(); !more) return more;
    body.append(buffered_, 0, size);
    buffered_.erase(0, size);
    return {};
  }

  std::expected<std::string, HttpRefusal> Line() {
    for (;;) {
      const size_t end = buffered_.find('\n');
      if (end != std::string::npos) {
        std::string line = buffered_.substr(0, end);
        buffered_.erase(0, end + 1);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        return line;
      }
      if (buffered_.size() > limits_.max_header_line)
        return Refusal(400, "bad_request", "a chunk size line is too long");
      if (auto more = Fill(); !more) return std::unexpected(more.error());
    }
  }

  std::expected<void, HttpRefusal> ReadChunked(std::string& body) {
    for (;;) {
      auto line = Line();
      if (!line) return std::unexpected(line.error());
      const std::string_view size_text = Trim(std::string_view(*line).substr(0, line->find(';')));
      size_t size = 0;
      const auto [end, ec] =
          std::from_chars(size_text.data(), size_text.data() + size_text.size(), size, 16);
      if (size_text.empty() || ec != std::errc() || end != size_text.data() + size_text.size())
        return Refusal(400, "bad_request", "a malformed chunk size");
      if (size > limits_.max_body || body.size() + size > limits_.max_body)
        return Refusal(413, "too_large",
                       fmt::format("the request body is over {} bytes", limits_.max_body));
      if (size == 0) {  // the trailer, up to its blank line
        for (size_t n = 0;; ++n) {
          auto trailer = Line();
          if (!trailer) return std::unexpected(trailer.error());
          if (trailer->empty()) return {};
          if (n >= limits_.max_headers)
            return Refusal(431, "headers_too_large", "too many trailer lines");
        }
      }
      if (auto data = Take(size, body); !data) return data;
      auto crlf = Line();
      if (!crlf) return std::unexpected(crlf.error());
      if (!crlf->empty()) return Refusal(400, "bad_request", "a chunk not ended by CRLF");
    }
  }

  std::expected<void, HttpRefusal> ReadBody(HttpRequest& request) {
    const std::string encoding = Lower(Trim(request.Header("content-encoding")));
    if (!encoding.empty() && encoding != "identity")
      return Refusal(
          415, "unsupported_encoding",
          fmt::format("Content-Encoding '{}': bodies are taken uncompressed only", encoding));
    const std::string transfer = Lower(Trim(request.Header("transfer-encoding")));
    if (!transfer.empty()) {
      if (transfer != "chunked")
        return Refusal(501, "not_implemented",
                       fmt::format("Transfer-Encoding '{}': only chunked is taken", transfer));
      if (request.HasHeader("content-length"))
        return Refusal(400, "bad_request", "both Content-Length and Transfer-Encoding");
      Continue(request);
      return ReadChunked(request.body);
    }
    if (!request.HasHeader("content-length")) return {};
    const std::string declared = request.Header("content-length");
    const std::string_view text = Trim(declared);
    uint64_t length = 0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), length);
    if (ec == std::errc::result_out_of_range)
      return Refusal(413, "too_large",
                     fmt::format("the request body is over {} bytes", limits_.max_body));
    if (text.empty() || ec != std::errc() || end != text.data() + text.size())
      return Refusal(400, "bad_request", "Content-Length is not a number");
    if (length > limits_.max_body)
      return Refusal(413, "too_large",
                     fmt::format("the request body is over {} bytes", limits_.max_body));
    Continue(request);
    return Take(size_t(length), request.body);
  }

  // Answers `Expect: 100-continue` once the head has been accepted.
  void Continue(const HttpRequest& request) {
    if (Lower(Trim(request.Header("expect"))) == "100-continue" && buffered_.empty())
      (void)stream_.Write("HTTP/1.1 100 Continue\r\n\r\n");
  }

  Stream& stream_;
  const HttpLimits& limits_;
  Clock::time_point deadline_;
  std::string buffered_;
  bool started_ = false, silent_ = false;
};

std::string ResponseHead(const HttpResponse& res, bool chunked) {
  std::string head = fmt::format("HTTP/1.1 {} {}\r\n", res.status, StatusText(res.status));
  if (!res.content_type.empty()) head += fmt::format("Content-Type: {}\r\n", res.content_type);
  for (const auto& [name, value] : res.headers) {
    // A header value comes from the daemon, but never lets a CR or LF through.
    std::string clean = value;
    std::replace_if(
        clean.begin(), clean.end(), [](char c) { return c == '\r' || c == '\n'; }, ' ');
    head += fmt::format("{}: {}\r\n", name, clean);
  }
  head += chunked ? "Transfer-Encoding: chunked\r\n"
                  : fmt::format("Content-Length: {}\r\n", res.body.size());
  head += "Connection: close\r\n\r\n";
  return head;
}

}  // namespace

std::string HttpRequest::Header(std::string_view name) const {
  for (const auto& [key, value] : headers)
    if (key == name) return value;
  return {};
}

bool HttpRequest::HasHeader(std::string_view name) const {
  return std::any_of(headers.begin(), headers.end(),
                     [&](const auto& h) { return h.first == name; });
}

std::optional<std::string> PercentDecode(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] != '%') {
      out += text[i];
      continue;
    }
    if (i + 2 >= text.size()) return std::nullopt;
    unsigned value = 0;
    const auto [end, ec] = std::from_chars(text.data() + i + 1, text.data() + i + 3, value, 16);
    if (ec != std::errc() || end != text.data() + i + 3) return std::nullopt;
    out += static_cast<char>(value);
    i += 2;
  }
  return out;
}

std::expected<HttpRequest, HttpRefusal> ParseRequestHead(std::string_view head,
                                                         const HttpLimits& limits) {
  HttpRequest request;
  size_t end = head.find('\n');
  std::string_view line = Trim(head.substr(0, end));
  if (line.size() > limits.max_request_line)
    return Refusal(414, "uri_too_long",
                   fmt::format("the request line is over {} bytes", limits.max_request_line));
  // METHOD SP TARGET SP VERSION
  const size_t first = line.find(' '), last = line.rfind(' ');
  if (first == std::string_view::npos || first == last)
    return Refusal(400, "bad_request", "a malformed request line");
  request.method = line.substr(0, first);
  request.target = Trim(line.substr(first + 1, last - first - 1));
  request.version = line.substr(last + 1);
  if (!IsToken(request.method)) return Refusal(400, "bad_request", "a malformed method");
  if (request.version != "HTTP/1.1" && request.version != "HTTP/1.0")
    return Refusal(505, "version_not_supported", "HTTP/1.0 and HTTP/1.1 are served");
  if (request.target.empty() || request.target[0] != '/' ||
      std::any_of(request.target.begin(), request.target.end(),
                  [](char c) { return static_cast<unsigned char>(c) <= 32 || c == 127; }))
    return Refusal(400, "bad_request", "the request target is not an absolute path");
  const size_t question = request.target.find('?');
  request.path = request.target.substr(0, question);
  if (question != std::string::npos) {
    std::string_view query = std::string_view(request.target).substr(question + 1);
    while (!query.empty()) {
      const std::string_view pair = query.substr(0, query.find('&'));
      query.remove_prefix(std::min(query.size(), pair.size() + 1));
      const size_t equals = pair.find('=');
      auto key = PercentDecode(pair.substr(0, equals));
      auto value = PercentDecode(equals == std::string_view::npos ? "" : pair.substr(equals + 1));
      if (!key || !value) return Refusal(400, "bad_request", "a malformed query string");
      request.query[*key] = *value;
    }
  }
  while (end != std::string_view::npos) {
    head.remove_prefix(end + 1);
    end = head.find('\n');
    line = head.substr(0, end);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty()) continue;
    if (line.size() > limits.max_header_line)
      return Refusal(431, "headers_too_large",
                     fmt::format("a header line is over {} bytes", limits.max_header_line));
    if (line.front() == ' ' || line.front() == '\t')
      return Refusal(400, "bad_request", "folded header lines are not taken");
    const size_t colon = line.find(':');
    if (colon == std::string_view::npos || !IsToken(line.substr(0, colon)))
      return Refusal(400, "bad_request", "a malformed header line");
    if (request.headers.size() >= limits.max_headers)
      return Refusal(431, "headers_too_large",
                     fmt::format("more than {} header lines", limits.max_headers));
    request.headers.emplace_back(Lower(line.substr(0, colon)),
                                 std::string(Trim(line.substr(colon + 1))));
  }
  return request;
}

std::string_view StatusText(int status) {
  switch (status) {
    case 100:
      return "Continue";
    case 200:
      return "OK";
    case 202:
      return "Accepted";
    case 400:
      return "Bad Request";
    case 401:
      return "Unauthorized";
    case 403:
      return "Forbidden";
    case 404:
      return "Not Found";
    case 405:
      return "Method Not Allowed";
    case 408:
      return "Request Timeout";
    case 409:
      return "Conflict";
    case 411:
      return "Length Required";
    case 413:
      return "Content Too Large";
    case 414:
      return "URI Too Long";
    case 415:
      return "Unsupported Media Type";
    case 431:
      return "Request Header Fields Too Large";
    case 500:
      return "Internal Server Error";
    case 501:
      return "Not Implemented";
    case 503:
      return "Service Unavailable";
    case 505:
      return "HTTP Version Not Supported";
    case 507:
      return "Insufficient Storage";
    default:
      return "Unknown";
  }
}

struct HttpServer::Impl {
  HttpLimits limits;
  Handler handler;
  Refuse refuse;
  int listener = -1;
  int wake[2] = {-1, -1};  // written by Stop() to end the accept loop
  std::thread acceptor;
  std::atomic<bool> stopping{false};

  struct Open {
    bool reserved = false;
    bool reading = true;  // its request is not read yet
    Clock::time_point since;
  };
  mutable std::mutex mutex;
  std::condition_variable idle;
  std::map<int, Open> open;  // the connections' sockets, shut down by Stop()
  int general = 0, reserved = 0, refusing = 0;

  void Accept();
  // Where a new connection goes: a general slot, a reserved one (the oldest reserved connection
  // still reading its request is cut to make room), or none (answered 503).
  enum class Slot { kGeneral, kReserved, kRefused, kDropped };
  Slot Admit(int fd);
  void Connection(int fd, Slot slot);
  // The reply to the request read off `stream`; `silent`: the client sent nothing, owes nothing.
  HttpResponse Respond(Stream& stream, bool reserved_slot, const std::function<void()>& read,
                       bool& silent);
  void Answer(Stream& stream, HttpResponse& res) const;
};

HttpServer::HttpServer(HttpLimits limits, Handler handler, Refuse refuse)
    : impl_(std::make_unique<Impl>()) {
  impl_->limits = limits;
  impl_->handler = std::move(handler);
  impl_->refuse = std::move(refuse);
}

HttpServer::~HttpServer() { Stop(); }

Status HttpServer::Start(const std::string& host, int port) {
  addrinfo hints{}, *found = nullptr;
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  const std::string service = std::to_string(port);
  if (const int e = getaddrinfo(host.c_str(), service.c_str(), &hints, &found); e != 0)
    return MakeError(ErrorCode::kInvalidArgument, "api.host '{}': {}", host, gai_strerror(e));
  int fd = -1, error = 0;
  for (addrinfo* a = found; a && fd < 0; a = a->ai_next) {
    fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    const int yes = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    if (bind(fd, a->ai_addr, a->ai_addrlen) != 0 || listen(fd, 128) != 0) {
      error = errno;
      close(fd);
      fd = -1;
    }
  }
  freeaddrinfo(found);
  if (fd < 0)
    return MakeError(error == EADDRINUSE ? ErrorCode::kBusy : ErrorCode::kIo,
                     "cannot listen on {}:{}: {}", host, port, std::strerror(error));
  sockaddr_storage bound{};
  socklen_t size = sizeof bound;
  getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &size);
  port_ = ntohs(bound.ss_family == AF_INET6 ? reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port
                                            : reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
  if (pipe2(impl_->wake, O_CLOEXEC) != 0) {
    close(fd);
    return MakeError(ErrorCode::kIo, "cannot make the API's wake pipe: {}", std::strerror(errno));
  }
  impl_->listener = fd;
  impl_->acceptor = std::thread([impl = impl_.get()] { impl->Accept(); });
  return Ok();
}

HttpServer::Impl::Slot HttpServer::Impl::Admit(int fd) {
  std::lock_guard lock(mutex);
  Open state{false, true, Clock::now()};
  if (general < limits.max_connections) {
    ++general;
    open[fd] = state;
    return Slot::kGeneral;
  }
  if (reserved >= limits.reserved_connections) {
    // Reserved connections must not be held by clients that never finish their request.
    auto oldest = open.end();
    for (auto it = open.begin(); it != open.end(); ++it)
      if (it->second.reserved && it->second.reading &&
          (oldest == open.end() || it->second.since < oldest->second.since))
        oldest = it;
    if (oldest != open.end() && reserved < 2 * limits.reserved_connections) {
      shutdown(oldest->first, SHUT_RDWR);
      oldest->second.reading = false;  // cut once
    } else if (refusing >= limits.max_connections) {
      return Slot::kDropped;  // a flood: not even a 503 for it
    } else {
      ++refusing;
      open[fd] = state;
      return Slot::kRefused;
    }
  }
  ++reserved;
  state.reserved = true;
  open[fd] = state;
  return Slot::kReserved;
}

void HttpServer::Impl::Accept() {
  auto log = Logger("daemon.api");
  for (;;) {
    pollfd p[2] = {{listener, POLLIN, 0}, {wake[0], POLLIN, 0}};
    if (poll(p, 2, -1) < 0 && errno != EINTR) {
      log->error("the API's listener failed: {}", std::strerror(errno));
      return;
    }
    if (stopping || p[1].revents) return;
    if (!(p[0].revents & POLLIN)) continue;
    const int fd = accept4(listener, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) {
      // Out of descriptors (EMFILE), or a connection reset before it was taken: wait a little
      // rather than spin, and go on.
      if (errno != EINTR && errno != ECONNABORTED)
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      continue;
    }
    const Slot slot = Admit(fd);
    if (slot == Slot::kDropped) {
      close(fd);
      continue;
    }
    std::thread([this, fd, slot] { Connection(fd, slot); }).detach();
  }
}

namespace {

// Closes the sending side and reads what the client still sends (up to half a second): closing
// with unread bytes would reset the connection and could destroy the reply before it is read.
void Linger(int fd) {
  shutdown(fd, SHUT_WR);
  const auto deadline = Clock::now() + std::chrono::milliseconds(500);
  char sink[16384];
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    pollfd p{fd, POLLIN, 0};
    if (left <= 0 || poll(&p, 1, int(left)) <= 0) return;
    if (recv(fd, sink, sizeof sink, 0) <= 0) return;
  }
}

}  // namespace

void HttpServer::Impl::Connection(int fd, Slot slot) {
  if (slot == Slot::kRefused) {
    SocketStream stream(fd, std::chrono::milliseconds(1000));
    HttpResponse res;
    refuse({503, "busy", "too many connections: try again"}, res);
    Answer(stream, res);
  } else {
    SocketStream stream(fd, limits.write_timeout);
    bool silent = false;
    HttpResponse res = Respond(
        stream, slot == Slot::kReserved,
        [&] {
          std::lock_guard lock(mutex);
          open[fd].reading = false;
        },
        silent);
    if (!silent) Answer(stream, res);
    res = HttpResponse{};  // a stream's share (the event streams' count) is given back now
  }
  Linger(fd);
  std::lock_guard lock(mutex);
  open.erase(fd);
  close(fd);
  --(slot == Slot::kGeneral ? general : slot == Slot::kReserved ? reserved : refusing);
  idle.notify_all();
}

void HttpServer::Impl::Answer(Stream& stream, HttpResponse& res) const {
  const bool streamed = bool(res.stream);
  if (!stream.Write(ResponseHead(res, streamed))) return;
  if (!streamed) {
    (void)stream.Write(res.body);
    return;
  }
  auto send = [&](std::string_view data) {
    if (stopping) return false;
    if (data.empty()) return true;
    return stream.Write(fmt::format("{:x}\r\n", data.size())) && stream.Write(data) &&
           stream.Write("\r\n");
  };
  try {
    while (!stopping && res.stream(send)) {
    }
  } catch (const std::exception& e) {
    Logger("daemon.api")->error("a streamed reply failed: {}", e.what());
    return;  // cut without its last chunk: the client sees that it was not whole
  }
  (void)stream.Write("0\r\n\r\n");
}

HttpResponse HttpServer::Impl::Respond(Stream& stream, bool reserved_slot,
                                       const std::function<void()>& read, bool& silent) {
  HttpLimits request_limits = limits;
  // A reserved connection serves an emergency stop: it has little time to say so.
  if (reserved_slot)
    request_limits.request_timeout =
        std::min(request_limits.request_timeout, std::chrono::milliseconds(2000));
  RequestReader reader(stream, request_limits, Clock::now() + request_limits.request_timeout);
  auto request = reader.Read();
  if (read) read();
  silent = !request && reader.silent();
  HttpResponse res;
  if (silent) return res;
  try {
    if (!request) {
      refuse(request.error(), res);
    } else {
      request->reserved = reserved_slot;
      handler(*request, res);
    }
  } catch (const std::exception& e) {
    Logger("daemon.api")->error("a request failed: {}", e.what());
    res = HttpResponse{};
    refuse({500, "internal", "an internal error (the daemon's log has it)"}, res);
  } catch (...) {
    Logger("daemon.api")->error("a request failed with an unknown exception");
    res = HttpResponse{};
    refuse({500, "internal", "an internal error (the daemon's log has it)"}, res);
  }
  return res;
}

void HttpServer::Stop() {
  if (!impl_ || impl_->listener < 0) return;
  impl_->stopping = true;
  if (impl_->wake[1] >= 0) (void)!write(impl_->wake[1], "x", 1);
  if (impl_->acceptor.joinable()) impl_->acceptor.join();
  std::unique_lock lock(impl_->mutex);
  for (const auto& [fd, state] : impl_->open) shutdown(fd, SHUT_RDWR);
  impl_->idle.wait(lock, [&] { return impl_->open.empty(); });
  lock.unlock();
  close(impl_->listener);
  impl_->listener = -1;
  for (int& fd : impl_->wake) {
    close(fd);
    fd = -1;
  }
}

int HttpServer::connections() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->general + impl_->reserved;
}

std::string HttpServer::Exchange(std::string_view sent, bool reserved) {
  MemoryStream stream(sent);
  bool silent = false;
  HttpResponse res = impl_->Respond(stream, reserved, {}, silent);
  if (silent) return {};
  res.stream = nullptr;
  stream.Write(ResponseHead(res, false));
  stream.Write(res.body);
  return std::move(stream.out());
}

}  // namespace toile::daemon
