// toile status | scan | sessions | watch | pause | resume | abort | continue | estop: the client of
// toiled's control API (docs/api.md). Changes send the bearer token from the daemon's token file;
// --json prints the API's answer as it is, for scripts.
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <regex>

#include "commands.h"
#include "toile/acquisition/plan.h"
#include "toile/core/files.h"
#include "toile/core/progress.h"

// Last: <resolv.h>, which httplib includes, defines a macro `_res` that Eigen's headers use.
#include <httplib.h>

namespace toile::cli {
namespace {

struct ClientArgs {
  std::string url, token_file;
  bool json = false;
};

struct Client {
  std::unique_ptr<httplib::Client> http;
  httplib::Headers auth;
};

// Every request sends the token: the API serves nothing else without it (but its health).
Result<Client> Connect(const ClientArgs& args) {
  Client c;
  c.http = std::make_unique<httplib::Client>(args.url);
  if (!c.http->is_valid())
    return MakeError(ErrorCode::kInvalidArgument, "--url '{}': not an http://HOST:PORT address",
                     args.url);
  c.http->set_connection_timeout(5, 0);
  c.http->set_read_timeout(600, 0);
  {
    auto read = ReadFileText(args.token_file);
    if (!read)
      return MakeError(ErrorCode::kNotFound,
                       "cannot read the API token ({}): give --token-file or TOILE_TOKEN_FILE "
                       "(toiled makes api-token in its storage directory)",
                       read.error().message());
    std::string token = *read;
    while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back())))
      token.pop_back();
    c.auth = {{"Authorization", "Bearer " + token}};
  }
  return c;
}

// The answer's JSON, or the API's error (or why it could not be reached) as an error.
Result<nlohmann::json> Answer(const httplib::Result& res, const ClientArgs& args) {
  if (!res)
    return MakeError(ErrorCode::kDisconnected,
                     "cannot reach toiled at {} ({}): is it running (toiled --storage DIR)?",
                     args.url, httplib::to_string(res.error()));
  auto body = nlohmann::json::parse(res->body, nullptr, false);
  if (res->status >= 400) {
    const std::string message = body.is_object() && body.contains("error")
                                    ? body["error"].value("message", res->body)
                                    : res->body;
    return MakeError(ErrorCode::kInvalidArgument, "toiled answered {}: {}", res->status, message);
  }
  return body;
}

int Print(const Result<nlohmann::json>& answer, const ClientArgs& args,
          const std::function<void(const nlohmann::json&)>& human) {
  if (!answer) return Fail(answer.error().message());
  if (args.json)
    fmt::print("{}\n", answer->dump(2));
  else
    human(*answer);
  return 0;
}

int Status(const ClientArgs& args) {
  auto c = Connect(args);
  if (!c) return Fail(c.error().message());
  return Print(
      Answer(c->http->Get("/api/v1/status", c->auth), args), args, [](const nlohmann::json& s) {
        fmt::print("{}", s.value("state", "?"));
        if (s.contains("session")) {
          const auto& p = s["progress"];
          fmt::print(" {}: {}/{} {}", s["session"].get<std::string>(), p.value("done", 0),
                     p.value("total", 0), p.value("step", ""));
        }
        if (s.contains("operator"))
          fmt::print("; waiting for the operator: {}", s["operator"].value("prompt", ""));
        const int active = s.value("jobs", 0), finished = s.value("jobs_finished", 0);
        fmt::print("; {}; {} finished; sessions in {}\n",
                   active == 0 ? std::string("no processing job under way")
                               : fmt::format("{} processing job(s) queued or running", active),
                   finished, s.value("storage", ""));
      });
}

int Sessions(const ClientArgs& args) {
  auto c = Connect(args);
  if (!c) return Fail(c.error().message());
  return Print(Answer(c->http->Get("/api/v1/sessions", c->auth), args), args,
               [](const nlohmann::json& l) {
                 for (const auto& s : l)
                   fmt::print("{:<40} {:<12} {:<22} {:>6} events{}\n", s.value("id", ""),
                              s.value("state", ""), s.value("plan", ""), s.value("events", 0),
                              s.contains("products") ? "  processed" : "");
               });
}

// Follows the session's events with a progress bar until it ends; 0 when it succeeded.
int Watch(const ClientArgs& args, std::string session) {
  auto c = Connect(args);
  if (!c) return Fail(c.error().message());
  if (session.empty()) {
    auto status = Answer(c->http->Get("/api/v1/status", c->auth), args);
    if (!status) return Fail(status.error().message());
    if (!status->contains("session")) return Fail("no session is scanning: give its id");
    session = (*status)["session"];
  }
  // From the start of the stream, so that a watch begun just after the scan misses nothing.
  ProgressBar bar(session, 1);
  std::string buffer, ended;
  int exit = 1;
  const std::regex type("event: (\\w+)"), data("data: (.*)");
  auto res = c->http->Get("/api/v1/events?after=0", c->auth, [&](const char* bytes, size_t size) {
    buffer.append(bytes, size);
    for (size_t end; (end = buffer.find("\n\n")) != std::string::npos; buffer.erase(0, end + 2)) {
      const std::string block = buffer.substr(0, end);
      std::smatch t, d;
      if (!std::regex_search(block, t, type) || !std::regex_search(block, d, data)) continue;
      const auto event = nlohmann::json::parse(d[1].str(), nullptr, false);
      if (!event.is_object() || event.value("session", "") != session) continue;
      if (args.json)
        fmt::print("{}\n", nlohmann::json{{"event", t[1].str()}, {"data", event}}.dump());
      if (t[1] == "step") {
        bar.SetTotal(event.value("total", 1));
        bar.Update(event.value("done", 0), event.value("step", ""));
      } else if (t[1] == "operator" && event.value("state", "") == "waiting") {
        fmt::print("\n>>> {}\n>>> when done: toile continue {}\n", event.value("prompt", ""),
                   session);
      } else if (t[1] == "session") {
        const std::string state = event.value("state", "");
        if (state != "scanning" && state != "paused") {
          ended =
              state + (event.contains("reason") ? ": " + event["reason"].get<std::string>() : "");
          exit = state == "success" ? 0 : 1;
          return false;
        }
      }
    }
    return true;
  });
  bar.Finish(ended.empty() ? "the stream ended" : ended);
  if (ended.empty() && !res && res.error() != httplib::Error::Canceled)
    return Fail(
        fmt::format("the event stream of {} broke: {}", args.url, httplib::to_string(res.error())));
  return ended.empty() ? 1 : exit;
}

int Post(const ClientArgs& args, const std::string& path, const nlohmann::json& body,
         const std::function<void(const nlohmann::json&)>& human) {
  auto c = Connect(args);
  if (!c) return Fail(c.error().message());
  return Print(Answer(c->http->Post(path.c_str(), c->auth, body.dump(), "application/json"), args),
               args, human);
}

// Answers the prompt that session's plan waits on, as the status shows it.
int Continue(const ClientArgs& args, const std::string& session) {
  auto c = Connect(args);
  if (!c) return Fail(c.error().message());
  auto status = Answer(c->http->Get("/api/v1/status", c->auth), args);
  if (!status) return Fail(status.error().message());
  if (status->value("session", "") != session)
    return Fail(fmt::format("session '{}' is not scanning", session));
  if (!status->contains("operator"))
    return Fail(fmt::format("session '{}' waits for no one", session));
  const nlohmann::json waiting = (*status)["operator"];
  const nlohmann::json body{{"kind", waiting.value("kind", "")},
                            {"index", waiting.value("index", 0)}};
  return Post(
      args, fmt::format("/api/v1/sessions/{}/continue", session), body, [&](const nlohmann::json&) {
        fmt::print("{}: done ({}), the plan goes on\n", session, waiting.value("prompt", ""));
      });
}

void AddClientOptions(CLI::App* command, ClientArgs& args) {
  command->add_option("--url", args.url, "toiled's API (also TOILE_URL)")->capture_default_str();
  command
      ->add_option("--token-file", args.token_file,
                   "the daemon's token file (also TOILE_TOKEN_FILE)")
      ->capture_default_str();
  command->add_flag("--json", args.json, "print the API's JSON answer");
}

// toile continue and toile estop.
void AddAnswerAndStopCommands(CLI::App& app, const std::shared_ptr<ClientArgs>& args,
                              int& exit_code) {
  auto* go_on = app.add_subcommand(
      "continue", "tell toiled the target its plan asked for is placed (a calibration plan)");
  AddClientOptions(go_on, *args);
  auto waiting = std::make_shared<std::string>();
  go_on->add_option("SESSION", *waiting, "the session scanning")->required();
  go_on->footer("The prompt is in toile status and toile watch.\nExample: toile continue cal-1\n");
  go_on->callback([=, &exit_code] { exit_code = Continue(*args, *waiting); });

  auto* estop = app.add_subcommand(
      "estop",
      "emergency stop: the arm halted, the lamp off, the projector black, the scan aborted");
  AddClientOptions(estop, *args);
  estop->footer("Example: toile estop\n");
  estop->callback([args, &exit_code] {
    exit_code = Post(*args, "/api/v1/estop", {}, [](const nlohmann::json& report) {
      fmt::print("emergency stop: done{}\n",
                 report.value("scan_aborted", false) ? ", the scan aborted" : "");
      if (report.contains("devices"))
        for (const auto& [device, stop] : report["devices"].items())
          fmt::print("  {}: {}\n", device, stop.value("did", ""));
    });
  });
}

}  // namespace

void AddClientCommands(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<ClientArgs>();
  const char* url = std::getenv("TOILE_URL");
  const char* token = std::getenv("TOILE_TOKEN_FILE");
  args->url = url ? url : "http://127.0.0.1:8750";
  args->token_file = token ? token : "/var/lib/toile/api-token";

  auto* status = app.add_subcommand("status", "what toiled is doing (the control API)");
  AddClientOptions(status, *args);
  status->footer("Example: toile status --url http://127.0.0.1:8750\n");
  status->callback([args, &exit_code] { exit_code = Status(*args); });

  auto* sessions = app.add_subcommand("sessions", "the sessions toiled holds, with their state");
  AddClientOptions(sessions, *args);
  sessions->footer("Example: toile sessions --json\n");
  sessions->callback([args, &exit_code] { exit_code = Sessions(*args); });

  auto* scan = app.add_subcommand("scan", "start a scan on toiled's rig");
  AddClientOptions(scan, *args);
  auto plan = std::make_shared<std::string>("standard");
  auto session = std::make_shared<std::string>();
  auto watch_it = std::make_shared<bool>(false);
  scan->add_option("PLAN", *plan, acquisition::PlanChoices())->capture_default_str();
  scan->add_option("--session", *session, "the session's id (a new one when left out)");
  scan->add_flag("--watch", *watch_it, "follow it with a progress bar until it ends");
  scan->footer("Example: toile scan geometry --session wall-1 --watch\n");
  scan->callback([=, &exit_code] {
    nlohmann::json body{{"plan", *plan}};
    if (!session->empty()) body["session"] = *session;
    std::string started;
    exit_code = Post(*args, "/api/v1/scans", body, [&](const nlohmann::json& a) {
      started = a.value("session", "");
      fmt::print("started {}\n", started);
    });
    if (exit_code == 0 && *watch_it) {
      if (started.empty()) started = *session;
      exit_code = Watch(*args, started.empty() ? *session : started);
    }
  });

  auto* watch = app.add_subcommand("watch", "follow a scan with a progress bar until it ends");
  AddClientOptions(watch, *args);
  watch->add_option("SESSION", *session, "the session (the one scanning when left out)");
  watch->footer("Example: toile watch wall-1   (exit status 0 when the scan succeeded)\n");
  watch->callback([=, &exit_code] { exit_code = Watch(*args, *session); });

  for (const char* action : {"pause", "resume", "abort"}) {
    auto* command = app.add_subcommand(
        action, fmt::format("{} the scan under way (between two frames)", action));
    AddClientOptions(command, *args);
    auto id = std::make_shared<std::string>();
    command->add_option("SESSION", *id, "the session scanning")->required();
    command->footer(fmt::format("Example: toile {} wall-1\n", action));
    command->callback([=, &exit_code, action = std::string(action)] {
      exit_code =
          Post(*args, fmt::format("/api/v1/sessions/{}/{}", *id, action), {},
               [&](const nlohmann::json&) { fmt::print("{} {}: requested\n", action, *id); });
    });
  }

  AddAnswerAndStopCommands(app, args, exit_code);
}

}  // namespace toile::cli
