// toiled against hostile clients, over loopback and in memory: bytes that are not UTF-8 in the
// path, the headers and the body, a 64 MiB header line, bodies over the limit (declared, chunked,
// compressed), a byte-a-second client, path traversal, a foreign Host, no token; then, during a
// scan, 30 event streams and 40 slow clients at once while the emergency stop is asked for. The
// daemon must stay alive, answer every request with a JSON error of a documented status, keep
// its memory, and stop the rig within a second.
#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

#include "../core/test_dir.h"
#include "small_rig.h"
#include "toile/daemon/api.h"
#include "toile/daemon/http_server.h"

extern char** environ;

namespace toile::daemon {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// The small simulated rig, slowed to 150 ms a frame so that a scan lasts while it is attacked.
fs::path WriteConfig(const fs::path& dir, const std::string& api,
                     const std::string& camera_extra = "", const std::string& extra = "") {
  testing::SmallRig rig;
  rig.frame_interval_ms = 150;
  rig.rings = "[{elevation_deg: 30, count: 12}, {elevation_deg: 60, count: 8}]";
  rig.camera_extra = camera_extra;
  rig.extra = "processing: {after_scan: false}\napi: " + api + "\n" + extra;
  return testing::WriteSmallRig(dir, rig);
}

int Connect(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(uint16_t(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

// Sends `bytes` (as much as the server takes before it closes) and reads the reply to its end.
std::string Exchange(int port, std::string_view bytes, int timeout_ms = 10000) {
  const int fd = Connect(port);
  if (fd < 0) return {};
  while (!bytes.empty()) {
    const ssize_t n = send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (n <= 0) break;  // the server refused the rest and closed
    bytes.remove_prefix(size_t(n));
  }
  shutdown(fd, SHUT_WR);
  std::string reply;
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  char buffer[65536];
  while (Clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 100) <= 0) continue;
    const ssize_t n = recv(fd, buffer, sizeof buffer, 0);
    if (n <= 0) break;
    reply.append(buffer, size_t(n));
  }
  close(fd);
  return reply;
}

struct Reply {
  int status = 0;
  nlohmann::json body;
  std::string raw;
};

Reply Parse(const std::string& raw) {
  Reply r{0, nullptr, raw};
  std::smatch m;
  if (std::regex_search(raw, m, std::regex("^HTTP/1\\.1 (\\d{3}) "))) r.status = std::stoi(m[1]);
  const size_t body = raw.find("\r\n\r\n");
  if (body != std::string::npos)
    r.body = nlohmann::json::parse(raw.substr(body + 4), nullptr, false);
  return r;
}

// Every error the API documents, and that it is JSON naming it.
void ExpectDocumentedError(const Reply& r, int status, const std::string& what) {
  EXPECT_EQ(r.status, status) << what << ": " << r.raw.substr(0, 300);
  ASSERT_TRUE(r.body.is_object()) << what << ": not JSON: " << r.raw.substr(0, 300);
  ASSERT_TRUE(r.body.contains("error")) << what;
  EXPECT_EQ(r.body["error"]["status"], status) << what;
  EXPECT_FALSE(r.body["error"].value("message", "").empty()) << what;
  EXPECT_EQ(r.body.dump().find("/tmp"), std::string::npos) << what << ": a path in " << r.body;
}

bool Alive(pid_t pid) { return kill(pid, 0) == 0 && waitpid(pid, nullptr, WNOHANG) == 0; }

std::string Get(const std::string& path, const std::string& token,
                const std::string& host = "127.0.0.1") {
  return fmt::format("GET {} HTTP/1.1\r\nHost: {}\r\nAuthorization: Bearer {}\r\n\r\n", path, host,
                     token);
}

std::string Post(const std::string& path, const std::string& token, const std::string& body) {
  return fmt::format(
      "POST {} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {}\r\nContent-Type: "
      "application/json\r\nContent-Length: {}\r\n\r\n{}",
      path, token, body.size(), body);
}

class Hostile : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path config = WriteConfig(
        dir_.path(), "{port: 0, max_body_kb: 4, request_timeout_ms: 2000, max_event_streams: 30}");
    const fs::path notify = dir_ / "notify";
    // The port comes from systemd's READY message: a socket plays systemd.
    notify_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    ASSERT_LT(notify.string().size(), sizeof address.sun_path);
    std::strcpy(address.sun_path, notify.c_str());
    ASSERT_EQ(bind(notify_, reinterpret_cast<sockaddr*>(&address), sizeof address), 0);
    timeval wait{30, 0};
    setsockopt(notify_, SOL_SOCKET, SO_RCVTIMEO, &wait, sizeof wait);
    std::vector<std::string> env;
    for (char** e = environ; *e; ++e) env.emplace_back(*e);
    env.push_back("NOTIFY_SOCKET=" + notify.string());
    std::vector<char*> envp;
    for (auto& e : env) envp.push_back(e.data());
    envp.push_back(nullptr);
    const std::string program = std::string(TOILE_BINARY_DIR) + "/daemon/toiled";
    const std::string config_arg = config.string(), storage = (dir_ / "store").string();
    std::vector<const char*> argv{program.c_str(), "--config",      config_arg.c_str(),
                                  "--storage",     storage.c_str(), nullptr};
    ASSERT_EQ(posix_spawn(&pid_, program.c_str(), nullptr, nullptr, const_cast<char**>(argv.data()),
                          envp.data()),
              0);
    char buffer[4096];
    const ssize_t n = recv(notify_, buffer, sizeof buffer, 0);
    ASSERT_GT(n, 0) << "toiled never said it was ready";
    const std::string ready(buffer, size_t(n));
    std::smatch m;
    ASSERT_TRUE(std::regex_search(ready, m, std::regex("API on 127\\.0\\.0\\.1:(\\d+)"))) << ready;
    port_ = std::stoi(m[1]);
    std::ifstream token(dir_ / "store" / "api-token");
    std::getline(token, token_);
    ASSERT_EQ(token_.size(), 64u);
  }
  void TearDown() override {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      int status = 0;
      waitpid(pid_, &status, 0);
      EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "toiled did not end cleanly";
    }
    if (notify_ >= 0) close(notify_);
  }

  testing::TempDir dir_;
  pid_t pid_ = 0;
  int notify_ = -1;
  int port_ = 0;
  std::string token_;
};

TEST_F(Hostile, MalformedAndOversizedRequestsGetJsonErrorsAndTheDaemonLives) {
  // The request that used to end the process: a path that is not UTF-8, with and without the
  // token.
  ExpectDocumentedError(Parse(Exchange(port_, "GET /%FF HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")), 401,
                        "/%FF without the token");
  ExpectDocumentedError(Parse(Exchange(port_, Get("/%FF", token_))), 404, "/%FF");
  ExpectDocumentedError(Parse(Exchange(port_, Get("/api/v1/sessions/%FF%FE%00x", token_))), 400,
                        "an id that is not UTF-8");
  ExpectDocumentedError(Parse(Exchange(port_, Get("/\xff\xfe/raw", token_))), 404, "raw bytes");
  ExpectDocumentedError(
      Parse(Exchange(port_,
                     "GET /api/v1/status HTTP/1.1\r\nHost: 127.0.0.1\r\nX-A: \xc3\x28\r\n"
                     "Authorization: Bearer " +
                         token_ + "\xff\r\n\r\n")),
      401, "headers that are not UTF-8");
  ExpectDocumentedError(
      Parse(Exchange(port_, Post("/api/v1/scans", token_, "{\"plan\": \"\xff\xfe\"}"))), 400,
      "a body that is not UTF-8");
  ExpectDocumentedError(
      Parse(Exchange(port_, Post("/api/v1/scans", token_, "{\"se\xc3\x28\": 1}"))), 400,
      "a field name that is not UTF-8");

  // Limits, before anything is authenticated.
  const std::string huge(64 << 20, 'a');
  const long rss_before = testing::ResidentKib(pid_);
  ExpectDocumentedError(
      Parse(Exchange(port_, "GET /api/v1/status HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Big: " + huge)),
      431, "a 64 MiB header line");
  std::string many = "GET /api/v1/status HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  for (int i = 0; i < 200; ++i) many += fmt::format("X-{}: y\r\n", i);
  ExpectDocumentedError(Parse(Exchange(port_, many + "\r\n")), 431, "200 headers");
  ExpectDocumentedError(
      Parse(Exchange(port_, "GET /" + std::string(9000, 'a') + " HTTP/1.1\r\n\r\n")), 414,
      "a 9000-byte target");
  ExpectDocumentedError(Parse(Exchange(port_,
                                       "POST /api/v1/scans HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                                       "Content-Length: 99999999999999999999999\r\n\r\n")),
                        413, "a Content-Length past 64 bits");
  ExpectDocumentedError(
      Parse(Exchange(port_,
                     "POST /api/v1/scans HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: "
                     "5000\r\n\r\n" +
                         std::string(5000, '{'))),
      413, "a body over max_body_kb");
  std::string chunked =
      "POST /api/v1/scans HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n\r\n";
  for (int i = 0; i < 10; ++i) chunked += "200\r\n" + std::string(512, ' ') + "\r\n";
  ExpectDocumentedError(Parse(Exchange(port_, chunked + "0\r\n\r\n")), 413,
                        "a chunked body over max_body_kb");
  ExpectDocumentedError(
      Parse(Exchange(port_,
                     "POST /api/v1/scans HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Encoding: "
                     "gzip\r\nContent-Length: 4\r\n\r\nabcd")),
      415, "a compressed body");
  ExpectDocumentedError(
      Parse(Exchange(port_, "\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03\r\n\r\n")), 400,
      "a TLS hello");
  const long grew = testing::ResidentKib(pid_) - rss_before;
  EXPECT_LT(grew, 16 * 1024) << "memory grew with what was sent";
  std::printf("a 64 MiB header line and the oversized bodies: RSS grew %ld KiB\n", grew);

  // A client that sends a byte at a time is cut at the request deadline (2 s here).
  {
    const int fd = Connect(port_);
    ASSERT_GE(fd, 0);
    const auto start = Clock::now();
    const std::string slow = "GET /api/v1/status HTTP/1.1\r\nHost: 127.0.0.1\r\n";
    std::string reply;
    for (size_t i = 0; i < slow.size() && Clock::now() - start < std::chrono::seconds(6); ++i) {
      if (send(fd, &slow[i], 1, MSG_NOSIGNAL) <= 0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    char buffer[4096];
    for (ssize_t n; (n = recv(fd, buffer, sizeof buffer, 0)) > 0;) reply.append(buffer, size_t(n));
    close(fd);
    ExpectDocumentedError(Parse(reply), 408, "a byte every 200 ms");
    EXPECT_LT(Clock::now() - start, std::chrono::milliseconds(3500));
  }

  // Who may ask, and for what.
  ExpectDocumentedError(Parse(Exchange(port_, Get("/api/v1/status", token_, "evil.example:8750"))),
                        403, "a foreign Host (DNS rebinding)");
  ExpectDocumentedError(
      Parse(Exchange(port_, Get("/api/v1/status",
                                std::string(1, token_[0] == '0' ? '1' : '0') + token_.substr(1)))),
      401, "a wrong token");
  for (const char* path : {"/api/v1/sessions/..%2F..%2Fetc", "/api/v1/sessions/%2Fetc%2Fpasswd",
                           "/api/v1/sessions/..", "/api/v1/sessions/x/frames/..%2Fjournal"})
    ExpectDocumentedError(Parse(Exchange(port_, Get(path, token_))), 400, path);
  ExpectDocumentedError(Parse(Exchange(port_, Get("/api/v1/sessions/%zz", token_))), 400,
                        "a malformed escape");
  for (const char* path : {"/api/v1/devices", "/api/v1/sessions", "/api/v1/events", "/metrics",
                           "/api/v1/openapi.json", "/api/v1/sessions/x/frames/1"})
    ExpectDocumentedError(
        Parse(Exchange(port_, fmt::format("GET {} HTTP/1.1\r\nHost: localhost\r\n\r\n", path))),
        401, std::string(path) + " without the token");
  const Reply health =
      Parse(Exchange(port_, "GET /api/v1/health HTTP/1.1\r\nHost: localhost:1\r\n\r\n"));
  EXPECT_EQ(health.status, 200);
  EXPECT_EQ(health.body, nlohmann::json({{"ok", true}}));
  const Reply status = Parse(Exchange(port_, Get("/api/v1/status", token_)));
  EXPECT_EQ(status.status, 200);
  EXPECT_EQ(status.body["state"], "idle");
  EXPECT_TRUE(Alive(pid_));
}

// During a scan: 30 event streams and 40 clients that send half a request, then the emergency
// stop. It is answered within a second, the arm halted and its lamp off, and the daemon keeps
// its memory and goes on serving.
TEST_F(Hostile, TheEmergencyStopIsAnsweredWithinASecondUnderLoad) {
  ASSERT_EQ(Parse(Exchange(port_, Post("/api/v1/scans", token_, R"({"session": "one"})"))).status,
            202);
  for (int i = 0; i < 300; ++i) {
    const Reply s = Parse(Exchange(port_, Get("/api/v1/status", token_)));
    if (s.body.is_object() &&
        s.body.value("progress", nlohmann::json::object()).value("done", 0) >= 3)
      break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const long rss_before = testing::ResidentKib(pid_);

  std::vector<int> held;
  for (int i = 0; i < 30; ++i) {
    const int fd = Connect(port_);
    ASSERT_GE(fd, 0);
    const std::string request = Get("/api/v1/events?after=0", token_);
    ASSERT_EQ(send(fd, request.data(), request.size(), MSG_NOSIGNAL), ssize_t(request.size()));
    held.push_back(fd);  // never read: the server's writes fill the socket and wait
  }
  for (int i = 0; i < 40; ++i) {
    const int fd = Connect(port_);
    ASSERT_GE(fd, 0);
    const std::string half = "POST /api/v1/scans HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Le";
    ASSERT_GT(send(fd, half.data(), half.size(), MSG_NOSIGNAL), 0);
    held.push_back(fd);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(Parse(Exchange(port_, Get("/api/v1/events", token_))).status, 503)
      << "30 streams held, 30 allowed";

  const auto start = Clock::now();
  const Reply stop = Parse(Exchange(port_, Post("/api/v1/estop", token_, "")));
  const auto took = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start);
  EXPECT_LT(took.count(), 1000) << "the emergency stop took " << took.count() << " ms";
  ASSERT_EQ(stop.status, 200) << stop.raw;
  EXPECT_EQ(stop.body["stopped"], true);
  EXPECT_EQ(stop.body["scan_aborted"], true);
  EXPECT_THAT(stop.body["devices"]["arm"]["did"].get<std::string>(), HasSubstr("halted"));
  EXPECT_THAT(stop.body["devices"]["arm"]["did"].get<std::string>(), HasSubstr("lamp off"));
  EXPECT_EQ(stop.body["devices"]["projector"]["did"], "black");

  const long grew = testing::ResidentKib(pid_) - rss_before;
#ifndef TOILE_SANITIZED  // ASan holds freed memory in its quarantine (256 MB): RSS measures that
  EXPECT_LT(grew, 16 * 1024) << "memory grew under the load";
#endif
  std::printf("emergency stop under 30 streams and 40 slow clients: %lld ms; RSS grew %ld KiB\n",
              static_cast<long long>(took.count()), grew);
  for (int fd : held) close(fd);
  EXPECT_TRUE(Alive(pid_));
  for (int i = 0; i < 100; ++i) {
    const Reply s = Parse(Exchange(port_, Get("/api/v1/sessions/one", token_)));
    if (s.body.is_object() && s.body.value("state", "") == "abort") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const Reply session = Parse(Exchange(port_, Get("/api/v1/sessions/one", token_)));
  EXPECT_EQ(session.body["state"], "abort") << "the scan ends as aborted, its journal whole";
}

// SIGUSR1 and SIGUSR2 pause and resume the service's scan, as they do a --session one.
TEST_F(Hostile, Sigusr1PausesAndSigusr2ResumesTheServicesScan) {
  ASSERT_EQ(Parse(Exchange(port_, Post("/api/v1/scans", token_, R"({"session": "sig"})"))).status,
            202);
  auto state = [&] {
    const Reply s = Parse(Exchange(port_, Get("/api/v1/status", token_)));
    return s.body.is_object() ? s.body.value("state", "") : "";
  };
  auto wait_for = [&](const std::string& wanted) {
    for (int i = 0; i < 100 && state() != wanted; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    return state();
  };
  ASSERT_EQ(wait_for("scanning"), "scanning");
  kill(pid_, SIGUSR1);
  EXPECT_EQ(wait_for("paused"), "paused");
  kill(pid_, SIGUSR2);
  EXPECT_EQ(wait_for("scanning"), "scanning");
  EXPECT_EQ(Parse(Exchange(port_, Post("/api/v1/sessions/sig/abort", token_, ""))).status, 200);
  EXPECT_EQ(wait_for("idle"), "idle");
}

// A camera gone for a minute is being waited for (reconnects with back-off) when the emergency
// stop comes: it is answered at once, the wait is given up, and the scan ends.
TEST(EmergencyStop, PreemptsADeviceThatIsWaitedFor) {
  testing::TempDir dir;
  WriteConfig(dir.path(), "{port: 0}",
              ", faults: {disconnect_after: 15, reconnect_after_ms: 60000}",
              "recovery: {reconnect_timeout_ms: 60000}\n");
  auto config = LoadDaemonConfig(dir / "toiled.yaml");
  ASSERT_TRUE(config) << config.error().message();
  Service service(*config, dir / "toiled.yaml", dir / "store");
  ASSERT_TRUE(service.StartScan("standard", "gone"));
  // Wait until the scan is waiting for its camera: no frame for a while.
  uint64_t frames = 0;
  for (int i = 0; i < 100; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    const uint64_t now = service.counters().frames;
    if (now > 0 && now == frames) break;
    frames = now;
  }
  ASSERT_GT(frames, 0u);
  const auto start = Clock::now();
  const EmergencyStopReport report = service.EmergencyStop();
  EXPECT_LT(Clock::now() - start, std::chrono::seconds(1)) << report.Describe();
  EXPECT_TRUE(report.ok()) << report.Describe();
  EXPECT_TRUE(report.scan_aborted);
  service.WaitForScan();
  EXPECT_LT(Clock::now() - start, std::chrono::seconds(3))
      << "the scan gave up waiting for its camera";
  auto session = service.Session("gone");
  ASSERT_TRUE(session) << session.error().message();
  EXPECT_NE((*session)["state"], "scanning");
}

// The same server over memory: every reply to a request that is not well formed is JSON with a
// documented status (what the fuzzer asserts too).
TEST(HttpServer, ParsesWithinItsLimits) {
  HttpLimits limits;
  limits.max_headers = 3;
  auto ok = ParseRequestHead("GET /a%20b?x=1&y=%41 HTTP/1.1\r\nHost: h\r\nX-A:  v \r\n", limits);
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->method, "GET");
  EXPECT_EQ(ok->path, "/a%20b");
  EXPECT_EQ(ok->query.at("y"), "A");
  EXPECT_EQ(ok->Header("x-a"), "v");
  EXPECT_EQ(
      ParseRequestHead("GET / HTTP/1.1\r\na: 1\r\nb: 2\r\nc: 3\r\nd: 4\r\n", limits).error().status,
      431);
  EXPECT_EQ(ParseRequestHead("GET / HTTP/2\r\n", limits).error().status, 505);
  EXPECT_EQ(ParseRequestHead("GET http://x/ HTTP/1.1\r\n", limits).error().status, 400);
  EXPECT_EQ(ParseRequestHead("GET / HTTP/1.1\r\n folded: x\r\n", limits).error().status, 400);
  EXPECT_FALSE(PercentDecode("%4"));
  EXPECT_FALSE(PercentDecode("%g1"));
  EXPECT_EQ(*PercentDecode("%2F..%2f"), "/../");

  HttpServer server(
      limits, [](const HttpRequest&, HttpResponse&) { throw std::runtime_error("a bug"); },
      [](const HttpRefusal& r, HttpResponse& res) {
        res.status = r.status;
        res.body = r.message;
      });
  const std::string reply = server.Exchange("GET / HTTP/1.1\r\nHost: h\r\n\r\n");
  EXPECT_THAT(reply, HasSubstr("HTTP/1.1 500 "));
  EXPECT_EQ(server.Exchange(""), "") << "a client that sent nothing is owed nothing";
  EXPECT_THAT(server.Exchange("\r\n\r\nGET / HTTP/1.1\r\nHost: h\r\n\r\n"),
              HasSubstr("HTTP/1.1 500 "))
      << "blank lines before a request are skipped: it reaches the handler";
}

}  // namespace
}  // namespace toile::daemon
