// Twenty clients at once against the API during simulated scans: status, sessions, a session,
// events, pause, resume, abort, the emergency stop, scans started and jobs cancelled, for a few
// seconds. Every reply has a documented status and is JSON, and the daemon answers afterwards.
// make tsan runs it under ThreadSanitizer.
#include <fmt/ranges.h>
#include <gtest/gtest.h>

#include <atomic>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "../core/test_dir.h"
#include "small_rig.h"
#include "toile/daemon/api.h"

// Last: <resolv.h>, which httplib includes, defines a macro `_res` that Eigen's headers use.
#include <httplib.h>

namespace toile::daemon {
namespace {

namespace fs = std::filesystem;

TEST(Stress, TwentyClientsHammerTheApiDuringAScan) {
  testing::TempDir dir;
  testing::SmallRig small;
  small.frame_interval_ms = 10;
  small.extra = "api: {port: 0}\n";
  testing::WriteSmallRig(dir.path(), small);
  auto config = LoadDaemonConfig(dir / "toiled.yaml");
  ASSERT_TRUE(config) << config.error().message();
  Service service(*config, dir / "toiled.yaml", dir / "store");
  const std::string token(64, 'f');
  auto api = ApiServer::Start(service, config->api, token);
  ASSERT_TRUE(api) << api.error().message();
  const int port = (*api)->port();

  const std::set<int> documented = {200, 202, 400, 401, 403, 404, 405, 408,
                                    409, 413, 414, 415, 431, 501, 503, 507};
  std::atomic<int> requests{0}, undocumented{0}, unanswered{0};
  std::mutex seen_mutex;
  std::vector<std::string> seen;  // the undocumented replies
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(6);
  std::vector<std::thread> clients;
  for (int c = 0; c < 20; ++c) {
    clients.emplace_back([&, c] {
      std::mt19937 random(c);
      httplib::Client client("127.0.0.1", port);
      client.set_read_timeout(10, 0);
      const httplib::Headers auth{{"Authorization", "Bearer " + token}};
      while (std::chrono::steady_clock::now() < until) {
        const std::string session = fmt::format("s{}", random() % 4);
        const unsigned pick = random() % 10, extra = random();
        auto post = [&](const std::string& path, const std::string& body = "") {
          return client.Post(path, auth, body, "application/json");
        };
        int chunks = 0;
        httplib::Result res = [&] {
          switch (pick) {
            case 0:
              return client.Get("/api/v1/status", auth);
            case 1:
              return client.Get("/api/v1/sessions", auth);
            case 2:
              return client.Get("/api/v1/sessions/" + session, auth);
            case 3:
              return post("/api/v1/sessions/" + session + "/pause");
            case 4:
              return post("/api/v1/sessions/" + session + "/resume");
            case 5:
              return post("/api/v1/sessions/" + session + "/abort");
            case 6:
              return post(
                  "/api/v1/scans",
                  nlohmann::json{{"session", fmt::format("{}-{}", session, extra % 1000)}}.dump());
            case 7:
              return client.Delete(fmt::format("/api/v1/jobs/{}", extra % 4 + 1), auth);
            case 8:
              return extra % 10 == 0 ? post("/api/v1/estop") : client.Get("/metrics", auth);
            default:  // an event stream read for a moment, then dropped
              return client.Get("/api/v1/events?after=0", auth,
                                [&](const char*, size_t) { return ++chunks < 3; });
          }
        }();
        if (pick == 9 && !res && res.error() == httplib::Error::Canceled) continue;
        ++requests;
        if (!res) {
          ++unanswered;
          continue;
        }
        // An event stream's body went to its receiver.
        const bool json = pick != 9 && res->get_header_value("Content-Type") == "application/json";
        if (!documented.contains(res->status) ||
            (json && nlohmann::json::parse(res->body, nullptr, false).is_discarded())) {
          ++undocumented;
          std::lock_guard lock(seen_mutex);
          seen.push_back(fmt::format("{} {}: {}", pick, res->status, res->body.substr(0, 300)));
        }
      }
    });
  }
  for (auto& t : clients) t.join();
  service.WaitForScan();
  EXPECT_GT(requests.load(), 200);
  EXPECT_EQ(undocumented.load(), 0) << fmt::format("{}", fmt::join(seen, "\n"));
  EXPECT_EQ(unanswered.load(), 0);
  httplib::Client after("127.0.0.1", port);
  auto status = after.Get("/api/v1/status", {{"Authorization", "Bearer " + token}});
  ASSERT_TRUE(status);
  EXPECT_EQ(status->status, 200);
  (*api)->Stop();
}

}  // namespace
}  // namespace toile::daemon
