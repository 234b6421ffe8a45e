// Raw HTTP requests to an in-process ApiServer, through the same reading and dispatch as a
// connection: every reply is a documented status, and every JSON reply parses (an error reply
// names its status). A 500 (a handler that threw) is a failure. The token is fixed, so the
// corpus reaches past authentication; the rig's devices cannot be opened, so a scan or an
// emergency stop ends at once.
#include <set>

#include "fuzz.h"
#include "toile/daemon/api.h"

namespace fs = std::filesystem;
using toile::fuzz::Require;
using namespace toile::daemon;

namespace {

constexpr const char* kToken = "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";

ApiServer& Server() {
  static std::unique_ptr<Service> service;
  static std::unique_ptr<ApiServer> server = [] {
    const fs::path dir = toile::fuzz::Scratch() / "api";
    fs::create_directories(dir / "storage");
    std::ofstream(dir / "toiled.yaml") << "devices:\n"
                                       << "  camera: {driver: replay, session: missing}\n"
                                       << "  projector: {driver: replay, session: missing}\n"
                                       << "  arm: {driver: replay, session: missing}\n"
                                       << "processing: {after_scan: false}\n"
                                       << "api: {port: 0, max_body_kb: 4}\n";
    auto config = LoadDaemonConfig(dir / "toiled.yaml");
    Require(bool(config), config ? "" : config.error().message());
    service = std::make_unique<Service>(*config, dir / "toiled.yaml", dir / "storage");
    auto api = ApiServer::Create(*service, config->api, kToken);
    Require(bool(api), api ? "" : api.error().message());
    return std::move(*api);
  }();
  return *server;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string reply =
      Server().Exchange(std::string_view(reinterpret_cast<const char*>(data), size));
  if (reply.empty()) return 0;  // the client sent nothing
  Require(reply.starts_with("HTTP/1.1 ") && reply.size() > 12, "a status line");
  const int status = std::atoi(reply.substr(9, 3).c_str());
  static const std::set<int> documented = {200, 202, 400, 401, 403, 404, 405, 408, 409,
                                           413, 414, 415, 431, 501, 503, 505, 507};
  Require(documented.contains(status), "a documented status: " + reply.substr(0, 40));
  const size_t head_end = reply.find("\r\n\r\n");
  Require(head_end != std::string::npos, "a whole head");
  const std::string head = reply.substr(0, head_end), body = reply.substr(head_end + 4);
  if (head.find("Content-Type: application/json") == std::string::npos) return 0;
  const auto json = nlohmann::json::parse(body, nullptr, false);
  Require(!json.is_discarded(), "a JSON reply parses");
  if (status >= 400 && json.is_object() && json.contains("error"))
    Require(json["error"].value("status", 0) == status, "an error names its status");
  return 0;
}
