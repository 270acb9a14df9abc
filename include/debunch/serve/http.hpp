// The HTTP/1.1 face of `debunch serve`, on cpp-httplib: routes to Service, a
// sized thread pool (one connection per thread), read/write and keep-alive timeouts,
// bodies over kMaxRequestBody refused with 413, TLS when given a certificate, and a clean
// drain on SIGTERM or SIGINT.
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "debunch/serve/service.hpp"

namespace debunch {

struct HttpOptions {
  std::string host = "127.0.0.1";
  int port = 8080;              // 0: any free port (printed)
  int threads = 32;             // connections served at once
  int timeout_s = 5;            // read, write and keep-alive idle timeout
  std::string cert, key;        // TLS when both are given
};

// The dashboard page of GET / (dashboard.cpp).
const std::string& dashboard_html();
// The response headers of GET /: a Content-Security-Policy that lets only the page's own
// script and style run (by their SHA-256) and fetch only from this origin,
// X-Content-Type-Options: nosniff, X-Frame-Options: DENY.
const std::vector<std::pair<std::string, std::string>>& dashboard_headers();

// The methods a known path answers ("GET, HEAD", "POST"), or empty for an unknown path: a
// known path asked with another method is 405 with this as its Allow header.
std::string allowed_methods(const std::string& path);

// Throws debunch::Error when the TLS options cannot be used (one of --cert, --key without
// the other, or a certificate and key the TLS library refuses); checked before anything
// else is created.
void check_tls(const HttpOptions& options);

// Serves until SIGTERM or SIGINT, then finishes the requests in flight and returns.
// `on_listening(port)` is called once the socket is bound.
void serve_http(Service& service, const HttpOptions& options, const std::function<void(int)>& on_listening);

}  // namespace debunch
