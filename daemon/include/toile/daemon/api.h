// toiled's control API: HTTP/JSON on 127.0.0.1 by default (docs/api.md). Every request but
// GET /api/v1/health needs `Authorization: Bearer TOKEN`, the token kept in a file made 0600 at
// first start (`toile` reads it), and a Host header the daemon answers to. Errors are JSON with a
// 4xx/5xx status and a message that names the field or the resource; bodies have a size limit; ids
// are validated so that nothing outside the storage root can be named. /api/v1/openapi.json
// describes it all, made from the same route table that serves it.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "toile/daemon/service.h"

namespace toile::daemon {

// The token in `file`, made (32 random bytes, hex, mode 0600) when the file does not exist; a
// file that others can read is refused.
Result<std::string> LoadOrCreateToken(const std::filesystem::path& file);

class ApiServer {
 public:
  // Listens on options.host:options.port (port 0: any free port, see port()).
  static Result<std::unique_ptr<ApiServer>> Start(Service& service, const ApiOptions& options,
                                                  const std::string& token);
  // The same server without a listener: for Exchange() alone (fuzzing).
  static Result<std::unique_ptr<ApiServer>> Create(Service& service, const ApiOptions& options,
                                                   const std::string& token);
  ~ApiServer();
  int port() const { return port_; }
  void Stop();
  // One request's raw bytes in, the raw reply out, as a connection would have them (a streamed
  // reply's body is not run).
  std::string Exchange(std::string_view request);

 private:
  ApiServer() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
};

// The OpenAPI 3 document of the API.
nlohmann::json OpenApiDocument();

}  // namespace toile::daemon
