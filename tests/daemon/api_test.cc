// The control API over loopback, on the small simulated rig: the token, the refusals (400 naming
// the field, 404, ids that would leave the storage root, 413), a scan started, watched through
// the event stream (every step, in order) and processed; /metrics in Prometheus' text format.
#include "toile/daemon/api.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <fstream>
#include <regex>
#include <sstream>

#include "../core/test_dir.h"
#include "toile/core/recording.h"

// Last: <resolv.h>, which httplib includes, defines a macro `_res` that Eigen's headers use.
#include <httplib.h>

extern char** environ;

namespace toile::daemon {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

// The small simulated rig at full speed, 18 lamp positions, processed after each scan.
fs::path WriteConfig(const fs::path& dir) {
  fs::copy_file(std::string(TOILE_SOURCE_DIR) + "/tests/sim/data/small-rig.yaml", dir / "rig.yaml");
  std::ofstream(dir / "toiled.yaml")
      << "devices:\n"
      << "  camera: {driver: sim, rig: rig.yaml, serial: CAM}\n"
      << "  projector: {driver: sim, rig: rig.yaml}\n"
      << "  arm: {driver: sim, rig: rig.yaml}\n"
      << "scan:\n"
      << "  geometry_exposures_us: [4000]\n"
      << "  reflectance_exposures_us: [5000]\n"
      << "  phase_steps: 4\n"
      << "  rings: [{elevation_deg: 25, count: 8}, {elevation_deg: 50, count: 6, "
         "azimuth_offset_deg: 30}, {elevation_deg: 75, count: 4}]\n"
      << "storage: {margin_mb: 1}\n"
      << "api: {port: 0, max_body_kb: 4}\n";
  return dir / "toiled.yaml";
}

class Api : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path config = WriteConfig(dir_.path());
    auto options = LoadDaemonConfig(config);
    ASSERT_TRUE(options) << options.error().message();
    service_ = std::make_unique<Service>(*options, config, dir_ / "sessions");
    auto token = LoadOrCreateToken(dir_ / "sessions" / "api-token");
    ASSERT_TRUE(token) << token.error().message();
    token_ = *token;
    auto api = ApiServer::Start(*service_, options->api, token_);
    ASSERT_TRUE(api) << api.error().message();
    api_ = std::move(*api);
    client_ = std::make_unique<httplib::Client>("127.0.0.1", api_->port());
    client_->set_read_timeout(60, 0);
  }
  void TearDown() override {
    if (service_) service_->WaitForScan();
    api_.reset();
    service_.reset();
  }

  httplib::Headers Auth() const { return {{"Authorization", "Bearer " + token_}}; }
  // A POST with the token; its status and JSON body.
  std::pair<int, nlohmann::json> Post(const std::string& path, const std::string& body = "{}") {
    auto res = client_->Post(path.c_str(), Auth(), body, "application/json");
    if (!res) return {0, {}};
    return {res->status, nlohmann::json::parse(res->body, nullptr, false)};
  }
  std::pair<int, nlohmann::json> Get(const std::string& path) {
    auto res = client_->Get(path.c_str(), Auth());
    if (!res) return {0, {}};
    return {res->status, nlohmann::json::parse(res->body, nullptr, false)};
  }
  static std::string Message(const nlohmann::json& body) {
    return body.is_object() && body.contains("error") ? body["error"].value("message", "") : "";
  }

  testing::TempDir dir_;
  std::unique_ptr<Service> service_;
  std::unique_ptr<ApiServer> api_;
  std::unique_ptr<httplib::Client> client_;
  std::string token_;
};

TEST_F(Api, TheTokenFileIsPrivateAndChangesNeedTheToken) {
  struct stat st {};
  ASSERT_EQ(stat((dir_ / "sessions" / "api-token").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  EXPECT_EQ(*LoadOrCreateToken(dir_ / "sessions" / "api-token"), token_) << "kept across starts";
  chmod((dir_ / "sessions" / "api-token").c_str(), 0644);
  auto readable = LoadOrCreateToken(dir_ / "sessions" / "api-token");
  ASSERT_FALSE(readable);
  EXPECT_THAT(readable.error().message(), HasSubstr("chmod 600"));

  auto none = client_->Post("/api/v1/scans", "{}", "application/json");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 401);
  EXPECT_THAT(none->body, HasSubstr("Bearer"));
  auto wrong =
      client_->Post("/api/v1/estop", {{"Authorization", "Bearer 1234"}}, "", "application/json");
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->status, 401);
  auto reading = client_->Get("/api/v1/status");
  ASSERT_TRUE(reading);
  EXPECT_EQ(reading->status, 401) << "reading needs the token too";
  EXPECT_EQ(Get("/api/v1/status").first, 200);
  auto health = client_->Get("/api/v1/health");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200) << "health alone is open";

  // A token file that is a link, or that another user owns, is refused.
  fs::create_symlink(dir_ / "sessions" / "api-token", dir_ / "link-token");
  auto linked = LoadOrCreateToken(dir_ / "link-token");
  ASSERT_FALSE(linked);
  EXPECT_THAT(linked.error().message(), HasSubstr("symbolic link"));
  if (geteuid() == 0) {
    std::ofstream(dir_ / "foreign-token") << std::string(64, 'a') << "\n";
    chmod((dir_ / "foreign-token").c_str(), 0600);
    ASSERT_EQ(chown((dir_ / "foreign-token").c_str(), 65534, 65534), 0);
    auto foreign = LoadOrCreateToken(dir_ / "foreign-token");
    ASSERT_FALSE(foreign);
    EXPECT_THAT(foreign.error().message(), HasSubstr("belongs to user 65534"));
  }
}

TEST_F(Api, BadRequestsAreRefusedNamingWhatIsWrong) {
  auto [malformed, m] = Post("/api/v1/scans", "{\"plan\": ");
  EXPECT_EQ(malformed, 400);
  EXPECT_THAT(Message(m), HasSubstr("not JSON"));
  auto [field, f] = Post("/api/v1/scans", R"({"plan": "standard", "sesion": "a"})");
  EXPECT_EQ(field, 400);
  EXPECT_THAT(Message(f), HasSubstr("'sesion'"));
  auto [plan, p] = Post("/api/v1/scans", R"({"plan": "everything"})");
  EXPECT_EQ(plan, 400);
  EXPECT_THAT(Message(p), HasSubstr("field 'plan'"));
  auto [type, t] = Post("/api/v1/scans", R"({"plan": 3})");
  EXPECT_EQ(type, 400);
  EXPECT_THAT(Message(t), HasSubstr("'plan' must be a string"));

  auto [unknown, u] = Get("/api/v1/sessions/nothing-here");
  EXPECT_EQ(unknown, 404);
  EXPECT_THAT(Message(u), HasSubstr("no session 'nothing-here'"));
  EXPECT_EQ(Get("/api/v1/jobs/7").first, 405) << "no GET there";
  EXPECT_EQ(client_->Delete("/api/v1/jobs/7", Auth())->status, 404);

  // Ids that would reach outside the storage root.
  for (const std::string bad : {"../outside", "/etc/passwd", "..", ".hidden", "a/b"}) {
    auto [status, body] = Post("/api/v1/scans", nlohmann::json{{"session", bad}}.dump());
    EXPECT_EQ(status, 400) << bad;
    EXPECT_THAT(Message(body), HasSubstr("an id is")) << bad;
  }
  for (const std::string path :
       {"/api/v1/sessions/..%2F..%2Fetc", "/api/v1/sessions/%2Fetc%2Fpasswd", "/api/v1/sessions/..",
        "/api/v1/sessions/x/frames/..%2Fjournal"}) {
    EXPECT_EQ(Get(path).first, 400) << path;
  }
  EXPECT_EQ(Post("/api/v1/sessions/..%2Fx/pause").first, 400);
  EXPECT_FALSE(fs::exists(dir_ / "outside"));

  const std::string big(5 * 1024, ' ');
  auto [large, l] = Post("/api/v1/scans", R"({"plan": "standard")" + big + "}");
  EXPECT_EQ(large, 413);
  EXPECT_THAT(Message(l), HasSubstr("over 4096 bytes"));
  EXPECT_EQ(Post("/api/v1/sessions/nothing-here/pause").first, 404);

  // The dashboard's files, without the token; nothing else of the disk.
  auto page = client_->Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_THAT(page->get_header_value("Content-Type"), HasSubstr("text/html"));
  EXPECT_THAT(page->get_header_value("Content-Security-Policy"), HasSubstr("default-src 'self'"));
  EXPECT_THAT(page->body, HasSubstr("EMERGENCY STOP"));
  EXPECT_EQ(client_->Get("/ui/dashboard.js")->status, 200);
  for (const char* path :
       {"/ui/../../sessions/api-token", "/ui/%2e%2e%2fapi-token", "/ui/missing.js",
        "/ui/dashboard.js.bak", "/ui/sub/dashboard.js", "/index.html"})
    EXPECT_EQ(client_->Get(path)->status, path == std::string("/index.html") ? 401 : 404) << path;

  // The operator's continue: its two fields, then a session that is not scanning.
  for (const std::string body :
       {R"({})", R"({"kind": "board"})", R"({"kind": "board", "index": -1})",
        R"({"kind": "board", "index": "2"})", R"({"index": 2})"}) {
    auto [status, reply] = Post("/api/v1/sessions/nothing-here/continue", body);
    EXPECT_EQ(status, 400) << body;
    EXPECT_THAT(Message(reply), HasSubstr("'index'")) << body;
  }
  EXPECT_EQ(
      Post("/api/v1/sessions/nothing-here/continue", R"({"kind": "board", "index": 0})").first,
      404);
}

// A browser signs in with the token once; its cookie then lets the page read, change and follow
// the events, from this daemon's pages only, until it signs out.
TEST_F(Api, ABrowserSignsInWithTheTokenAndItsCookieLetsItIn) {
  EXPECT_EQ(client_->Post("/api/v1/sign-in", "", "application/json")->status, 401);
  auto signed_in = client_->Post("/api/v1/sign-in", Auth(), "", "application/json");
  ASSERT_TRUE(signed_in);
  ASSERT_EQ(signed_in->status, 200);
  const std::string set = signed_in->get_header_value("Set-Cookie");
  EXPECT_THAT(set, HasSubstr("HttpOnly"));
  EXPECT_THAT(set, HasSubstr("SameSite=Strict"));
  std::smatch m;
  ASSERT_TRUE(std::regex_search(set, m, std::regex("toile_session=([0-9a-f]{64});")));
  const httplib::Headers cookie{{"Cookie", "theme=dark; toile_session=" + m[1].str()}};

  EXPECT_EQ(client_->Get("/api/v1/status", cookie)->status, 200);
  EXPECT_EQ(client_->Post("/api/v1/sessions/none/pause", cookie, "", "application/json")->status,
            404)
      << "let in: the session does not exist";
  httplib::Headers same_site = cookie, cross_site = cookie;
  same_site.emplace("Origin", fmt::format("http://127.0.0.1:{}", api_->port()));
  cross_site.emplace("Origin", "https://evil.example");
  EXPECT_EQ(client_->Post("/api/v1/sessions/none/pause", same_site, "", "application/json")->status,
            404);
  auto forged = client_->Post("/api/v1/sessions/none/pause", cross_site, "", "application/json");
  EXPECT_EQ(forged->status, 403);
  EXPECT_THAT(forged->body, HasSubstr("evil.example"));
  EXPECT_EQ(
      client_->Get("/api/v1/status", {{"Cookie", "toile_session=" + std::string(64, 'a')}})->status,
      401);
  EXPECT_EQ(client_->Post("/api/v1/sign-in", cookie, "", "application/json")->status, 403)
      << "a cookie is not exchanged for another";

  // The event stream opens with the cookie alone.
  httplib::Client watch("127.0.0.1", api_->port());
  watch.set_read_timeout(5, 0);
  std::string first;
  auto stream = watch.Get("/api/v1/events?after=0", cookie, [&](const char* data, size_t size) {
    first.append(data, size);
    return false;
  });
  EXPECT_FALSE(first.empty());

  EXPECT_EQ(client_->Post("/api/v1/sign-out", cookie, "", "application/json")->status, 200);
  EXPECT_EQ(client_->Get("/api/v1/status", cookie)->status, 401) << "signed out";
}

// Every step of a scan, in order, through the event stream; then the session processed.
TEST_F(Api, AScanIsWatchedStepByStepAndProcessed) {
  std::vector<std::string> steps;
  std::string ended_state;
  std::thread watcher([&] {
    httplib::Client watch("127.0.0.1", api_->port());
    watch.set_read_timeout(120, 0);
    std::string buffer;
    bool scanned = false;
    watch.Get("/api/v1/events?after=0", Auth(), [&](const char* data, size_t size) {
      buffer.append(data, size);
      for (size_t end; (end = buffer.find("\n\n")) != std::string::npos; buffer.erase(0, end + 2)) {
        const std::string block = buffer.substr(0, end);
        std::smatch m;
        std::string type, json;
        if (std::regex_search(block, m, std::regex("event: (\\w+)"))) type = m[1];
        if (std::regex_search(block, m, std::regex("data: (.*)"))) json = m[1];
        if (type.empty()) continue;
        const auto event = nlohmann::json::parse(json);
        if (type == "step") steps.push_back(event["step"]);
        if (type == "session" && event["state"] != "scanning") {
          ended_state = event["state"];
          scanned = true;
        }
        if (scanned && type == "job" &&
            (event["state"] == "succeeded" || event["state"] == "failed"))
          return false;  // the processing ended too
      }
      return true;
    });
  });
  auto [started, body] = Post("/api/v1/scans", R"({"plan": "standard", "session": "one"})");
  ASSERT_EQ(started, 202) << body.dump();
  EXPECT_EQ(body["session"], "one");
  auto [busy, b] = Post("/api/v1/scans", R"({"plan": "geometry"})");
  EXPECT_EQ(busy, 409) << "one scan at a time";
  EXPECT_THAT(Message(b), HasSubstr("'one' is scanning"));
  watcher.join();
  service_->WaitForScan();

  EXPECT_EQ(ended_state, "success");
  auto recording = ReadRecording(dir_ / "sessions" / "one");
  ASSERT_TRUE(recording) << recording.error().message();
  std::vector<std::string> recorded;
  for (const auto& e : recording->events) recorded.push_back(e.step_id);
  EXPECT_EQ(steps, recorded) << "every step, in order";

  auto [shown, session] = Get("/api/v1/sessions/one");
  ASSERT_EQ(shown, 200);
  EXPECT_EQ(session["state"], "success");
  EXPECT_EQ(session["events"], recorded.size());
  EXPECT_GT(session["products"]["copy"]["boxes"].get<int>(), 0) << session.dump();
  auto [listed, sessions] = Get("/api/v1/sessions");
  ASSERT_EQ(listed, 200);
  ASSERT_EQ(sessions.size(), 1u);
  auto [jobs_status, jobs] = Get("/api/v1/jobs");
  ASSERT_EQ(jobs_status, 200);
  ASSERT_EQ(jobs.size(), 1u);
  EXPECT_EQ(jobs[0]["state"], "succeeded");

  auto frame = client_->Get("/api/v1/sessions/one/frames/1", Auth());
  ASSERT_TRUE(frame);
  EXPECT_EQ(frame->status, 200);
  EXPECT_EQ(frame->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(frame->body.substr(1, 3), "PNG");
  EXPECT_EQ(Get("/api/v1/sessions/one/frames/100000").first, 404);
  EXPECT_EQ(Post("/api/v1/sessions/one/pause").first, 400) << "not scanning";
  EXPECT_EQ(Post("/api/v1/estop", "").first, 200);

  // /metrics in the text format: HELP and TYPE before each family's samples.
  auto metrics = client_->Get("/metrics", Auth());
  ASSERT_TRUE(metrics);
  ASSERT_EQ(metrics->status, 200);
  const std::regex help("# HELP ([a-zA-Z_:][a-zA-Z0-9_:]*) .+"),
      type("# TYPE ([a-zA-Z_:][a-zA-Z0-9_:]*) (counter|gauge|summary|histogram|untyped)"),
      sample(
          "([a-zA-Z_:][a-zA-Z0-9_:]*)(\\{[a-zA-Z_][a-zA-Z0-9_]*=\"[^\"]*\"(,[a-zA-Z_][a-zA-Z0-9_]*="
          "\"[^\"]*\")*\\})? "
          "(-?[0-9.eE+-]+|NaN|\\+Inf|-Inf)");
  std::istringstream lines(metrics->body);
  std::set<std::string> typed;
  std::map<std::string, double> values;
  for (std::string line; std::getline(lines, line);) {
    std::smatch m;
    if (std::regex_match(line, m, help)) continue;
    if (std::regex_match(line, m, type)) {
      typed.insert(m[1]);
      continue;
    }
    ASSERT_TRUE(std::regex_match(line, m, sample)) << "not a sample: " << line;
    const std::string name = m[1];
    const bool family_typed = typed.contains(name) || typed.contains(std::regex_replace(
                                                          name, std::regex("_(sum|count)$"), ""));
    EXPECT_TRUE(family_typed) << name << " has no TYPE before it";
    values[name] = std::stod(m[4]);
  }
  EXPECT_EQ(values["toile_frames_captured_total"], double(recorded.size()));
  EXPECT_GT(values["toile_frame_bytes_written_total"], 0);
  EXPECT_EQ(values["toile_step_duration_seconds_count"], double(recorded.size()));
  EXPECT_EQ(values["toile_emergency_stops_total"], 1);
}

TEST_F(Api, APausedScanWaitsAndAnAbortedOneEndsWithAbort) {
  ASSERT_EQ(Post("/api/v1/scans", R"({"session": "two"})").first, 202);
  for (int i = 0; i < 2000 && Get("/api/v1/status").second["progress"].value("done", 0) < 5; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ASSERT_EQ(Post("/api/v1/sessions/two/pause").first, 200);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const int held = Get("/api/v1/status").second["progress"].value("done", 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  auto [status, state] = Get("/api/v1/status");
  EXPECT_EQ(state["state"], "paused");
  EXPECT_EQ(state["progress"].value("done", 0), held) << "nothing taken while paused";
  ASSERT_EQ(Post("/api/v1/sessions/two/abort").first, 200);
  service_->WaitForScan();
  auto [shown, session] = Get("/api/v1/sessions/two");
  EXPECT_EQ(session["state"], "abort");
  EXPECT_FALSE(session.contains("products")) << "an aborted scan is not processed";

  // The OpenAPI document lists every route.
  auto [doc_status, doc] = Get("/api/v1/openapi.json");
  ASSERT_EQ(doc_status, 200);
  EXPECT_EQ(doc["openapi"], "3.0.3");
  for (const char* path : {"/api/v1/scans", "/api/v1/sessions/{id}/pause", "/api/v1/events",
                           "/metrics", "/api/v1/estop"})
    EXPECT_TRUE(doc["paths"].contains(path)) << path;
  EXPECT_TRUE(doc["paths"]["/api/v1/scans"]["post"].contains("security"));
  EXPECT_EQ(doc, OpenApiDocument());
}

// The toile client commands against the API: a scan started and watched to its end, the
// sessions listed for scripts, a refusal shown with the API's message.
TEST_F(Api, TheToileClientScansWatchesAndLists) {
  const std::string toile = std::string(TOILE_BINARY_DIR) + "/daemon/toile";
  const std::string env = fmt::format("TOILE_URL=http://127.0.0.1:{} TOILE_TOKEN_FILE={} ",
                                      api_->port(), (dir_ / "sessions" / "api-token").string());
  auto run = [&](const std::string& args) -> std::pair<int, std::string> {
    std::string out;
    FILE* pipe = popen((env + toile + " " + args + " 2>&1").c_str(), "r");
    if (!pipe) return {-1, ""};
    char buffer[4096];
    for (size_t n; (n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0;) out.append(buffer, n);
    const int status = pclose(pipe);
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
  };
  auto [scanned, scan_out] = run("scan standard --session c1 --watch");
  EXPECT_EQ(scanned, 0) << scan_out;
  EXPECT_THAT(scan_out, HasSubstr("started c1"));
  EXPECT_THAT(scan_out, HasSubstr("success"));
  auto [listed, list_out] = run("sessions --json");
  ASSERT_EQ(listed, 0) << list_out;
  const auto sessions = nlohmann::json::parse(list_out);
  ASSERT_EQ(sessions.size(), 1u);
  EXPECT_EQ(sessions[0]["id"], "c1");
  EXPECT_EQ(sessions[0]["state"], "success");
  auto [refused, refused_out] = run("pause c1");
  EXPECT_EQ(refused, 1);
  EXPECT_THAT(refused_out, HasSubstr("not scanning"));
  auto [nobody, nobody_out] = run("continue c1");
  EXPECT_EQ(nobody, 1);
  EXPECT_THAT(nobody_out, HasSubstr("'c1' is not scanning"));
  auto [no_token, no_token_out] = run("estop --token-file /nonexistent/api-token");
  EXPECT_EQ(no_token, 1);
  EXPECT_THAT(no_token_out, HasSubstr("--token-file"));
  auto [status, status_out] = run("status");
  EXPECT_EQ(status, 0);
  EXPECT_THAT(status_out, HasSubstr("idle"));
}

// toiled under a harness that plays systemd's side of the notify protocol: READY=1 once the API
// listens, watchdog pings while a scan makes progress, STOPPING=1 on SIGTERM.
TEST(Systemd, ToiledIsReadyAndFeedsTheWatchdogDuringAScan) {
  testing::TempDir dir;
  const fs::path config = WriteConfig(dir.path());
  const fs::path socket_path = dir / "notify";
  const int fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(fd, 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  ASSERT_LT(socket_path.string().size(), sizeof address.sun_path);
  std::strcpy(address.sun_path, socket_path.c_str());
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address), 0);
  timeval wait{30, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &wait, sizeof wait);

  std::vector<std::string> env;
  for (char** e = environ; *e; ++e) env.emplace_back(*e);
  env.emplace_back("NOTIFY_SOCKET=" + socket_path.string());
  env.emplace_back("WATCHDOG_USEC=200000");
  std::vector<char*> envp;
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  const std::string program = std::string(TOILE_BINARY_DIR) + "/daemon/toiled";
  const std::string config_arg = config.string(), storage = (dir / "store").string();
  std::vector<const char*> argv{program.c_str(), "--config",      config_arg.c_str(),
                                "--storage",     storage.c_str(), nullptr};
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, program.c_str(), nullptr, nullptr, const_cast<char**>(argv.data()),
                        envp.data()),
            0);
  auto receive = [&]() -> std::string {
    char buffer[4096];
    const ssize_t n = recv(fd, buffer, sizeof buffer, 0);
    return n > 0 ? std::string(buffer, size_t(n)) : std::string();
  };

  const std::string ready = receive();
  EXPECT_THAT(ready, HasSubstr("READY=1"));
  std::smatch m;
  ASSERT_TRUE(std::regex_search(ready, m, std::regex("API on 127\\.0\\.0\\.1:(\\d+)"))) << ready;
  const int port = std::stoi(m[1]);
  auto token = LoadOrCreateToken(dir / "store" / "api-token");
  ASSERT_TRUE(token) << token.error().message();
  httplib::Client client("127.0.0.1", port);
  auto started = client.Post("/api/v1/scans", {{"Authorization", "Bearer " + *token}},
                             R"({"session": "one"})", "application/json");
  ASSERT_TRUE(started);
  EXPECT_EQ(started->status, 202) << started->body;

  int pings_while_scanning = 0;
  bool scanned = false;
  for (int i = 0; i < 2000; ++i) {
    const std::string message = receive();
    ASSERT_FALSE(message.empty()) << "toiled went quiet";
    const bool scanning = message.find("scanning one") != std::string::npos;
    scanned |= scanning;
    pings_while_scanning += scanning && message.find("WATCHDOG=1") != std::string::npos;
    if (scanned && message.find("; idle") != std::string::npos) break;
  }
  EXPECT_TRUE(scanned);
  EXPECT_GE(pings_while_scanning, 3) << "the watchdog fed by the scan's progress";

  kill(pid, SIGTERM);
  bool stopping = false;
  for (int i = 0; i < 200 && !stopping; ++i) {
    const std::string message = receive();
    if (message.empty()) break;
    stopping = message.find("STOPPING=1") != std::string::npos;
  }
  EXPECT_TRUE(stopping);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  close(fd);
}

}  // namespace
}  // namespace toile::daemon
