#include "debunch/serve/http.hpp"

#include <httplib.h>
#include <pthread.h>
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <memory>
#include <regex>
#include <thread>
#include <vector>

#include "debunch/common/error.hpp"
#include "debunch/serve/gtfs_rt.hpp"

namespace debunch {

namespace {
// Many clients each hold a descriptor: take the hard limit.
void raise_descriptor_limit() {
  rlimit r{};
  if (getrlimit(RLIMIT_NOFILE, &r) == 0 && r.rlim_cur < r.rlim_max) {
    r.rlim_cur = r.rlim_max;
    setrlimit(RLIMIT_NOFILE, &r);
  }
}

void send(httplib::Response& res, const Reply& r) {
  res.status = r.status;
  res.set_content(r.body, r.content_type);
}

std::unique_ptr<httplib::SSLServer> tls_server(const HttpOptions& o) {
  if (o.cert.empty() || o.key.empty()) throw Error("serve: TLS needs both --cert and --key");
  auto tls = std::make_unique<httplib::SSLServer>(o.cert.c_str(), o.key.c_str());
  if (!tls->is_valid()) throw Error("serve: cannot use the TLS certificate " + o.cert + " and key " + o.key);
  return tls;
}

std::string header(const httplib::Request& req, const char* name) {
  return req.has_header(name) ? req.get_header_value(name) : std::string();
}

struct KnownPath {
  std::regex pattern;
  const char* allow;
};
}  // namespace

std::string allowed_methods(const std::string& path) {
  static const std::vector<KnownPath> known = [] {
    std::vector<KnownPath> k;
    k.push_back({std::regex(R"(/v1/lines/[^/]+/(arrivals|gtfs-rt))"), "POST"});
    k.push_back({std::regex(R"(/v1/lines/[^/]+/(state|events))"), "GET, HEAD"});
    k.push_back({std::regex(R"(/v1/lines|/healthz|/metrics|/)"), "GET, HEAD"});
    return k;
  }();
  for (const KnownPath& p : known) {
    if (std::regex_match(path, p.pattern)) return p.allow;
  }
  return {};
}

void check_tls(const HttpOptions& o) {
  if (!o.cert.empty() || !o.key.empty()) tls_server(o);
}

void serve_http(Service& service, const HttpOptions& o, const std::function<void(int)>& on_listening) {
  raise_descriptor_limit();
  std::unique_ptr<httplib::Server> server;
  if (!o.cert.empty() || !o.key.empty()) {
    server = tls_server(o);
  } else {
    server = std::make_unique<httplib::Server>();
  }
  httplib::Server& s = *server;
  const auto threads = static_cast<std::size_t>(o.threads);
  s.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  s.set_read_timeout(o.timeout_s, 0);
  s.set_write_timeout(o.timeout_s, 0);
  s.set_keep_alive_timeout(o.timeout_s);
  s.set_keep_alive_max_count(100000);
  s.set_tcp_nodelay(true);  // small replies: no Nagle delay
  // The larger limit of the two POST routes; .../arrivals refuses more than kMaxRequestBody itself.
  s.set_payload_max_length(std::max(kMaxRequestBody, kMaxFeedBody));

  // Every route is timed and counted for /metrics.
  const auto timed = [&service](std::string route, auto handler) {
    return [&service, route = std::move(route), handler](const httplib::Request& req, httplib::Response& res) {
      const auto t0 = std::chrono::steady_clock::now();
      send(res, handler(req));
      service.record_request(route, res.status,
                             std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    };
  };
  s.Post(R"(/v1/lines/([^/]+)/arrivals)", timed("arrivals", [&service](const httplib::Request& req) {
           return service.post_arrival(req.matches[1].str(), req.body, header(req, "Authorization"));
         }));
  s.Post(R"(/v1/lines/([^/]+)/gtfs-rt)", timed("gtfs-rt", [&service](const httplib::Request& req) {
           return service.post_gtfs_rt(req.matches[1].str(), req.body, header(req, "Content-Type"),
                                       header(req, "Authorization"));
         }));
  s.Get(R"(/v1/lines/([^/]+)/state)", timed("state", [&service](const httplib::Request& req) {
          return service.get_state(req.matches[1].str(), header(req, "Authorization"));
        }));
  s.Get(R"(/v1/lines/([^/]+)/events)", timed("events", [&service](const httplib::Request& req) {
          const std::string since = req.has_param("since") ? req.get_param_value("since") : std::string();
          return service.get_events(req.matches[1].str(), since, header(req, "Authorization"));
        }));
  s.Get("/v1/lines", timed("lines", [&service](const httplib::Request& req) {
          return service.get_lines(header(req, "Authorization"));
        }));
  s.Get("/healthz", timed("healthz", [&service](const httplib::Request&) { return service.healthz(); }));
  s.Get("/metrics", timed("metrics", [&service](const httplib::Request&) { return service.metrics(); }));
  s.Get("/", [&service](const httplib::Request&, httplib::Response& res) {
    const auto t0 = std::chrono::steady_clock::now();
    send(res, Reply{200, dashboard_html(), "text/html; charset=utf-8"});
    for (const auto& [name, value] : dashboard_headers()) res.set_header(name, value);
    service.record_request("dashboard", res.status,
                           std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  });
  // A known path with a method it does not answer: 405 and the methods it does (before
  // the body is read).
  s.set_pre_routing_handler([&service](const httplib::Request& req, httplib::Response& res) {
    const std::string allow = allowed_methods(req.path);
    if (allow.empty()) return httplib::Server::HandlerResponse::Unhandled;
    for (std::size_t at = 0; at <= allow.size();) {
      const std::size_t end = std::min(allow.find(", ", at), allow.size());
      if (allow.compare(at, end - at, req.method) == 0) return httplib::Server::HandlerResponse::Unhandled;
      at = end + 2;
    }
    send(res, Service::error(405, "method",
                             req.method + " is not a method of " + req.path + " (allowed: " + allow + ")"));
    res.set_header("Allow", allow);
    service.record_request("other", 405, 0.0);
    return httplib::Server::HandlerResponse::Handled;
  });
  // Errors httplib answers itself (no route, 413, a bad request line) get a JSON body too.
  s.set_error_handler([&service](const httplib::Request&, httplib::Response& res) {
    if (!res.body.empty()) return;
    std::string message = "no such route";
    std::string field = "path";
    if (res.status == 413) {
      message = "the body is larger than " + std::to_string(std::max(kMaxRequestBody, kMaxFeedBody)) +
                " bytes (" + std::to_string(kMaxRequestBody) + " for JSON arrivals)";
      field = "body";
    } else if (res.status != 404) {
      message = "bad request";
      field = "";
    }
    send(res, Service::error(res.status, field, message));
    service.record_request("other", res.status, 0.0);
  });
  s.set_exception_handler([](const httplib::Request&, httplib::Response& res, const std::exception_ptr& ep) {
    std::string what = "unknown exception";
    try {
      std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    std::fprintf(stderr, "debunch serve: internal error: %s\n", what.c_str());  // the details to the log only
    send(res, Service::error(500, "", "internal error (see the service's log)"));
  });

  // SIGTERM / SIGINT: stop accepting, drain, return. Blocked here so that only the watcher
  // thread takes them (the pool threads inherit the mask).
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  int port = o.port;
  if (port == 0) {
    port = s.bind_to_any_port(o.host);
    if (port < 0) throw Error("serve: cannot listen on " + o.host);
  } else if (!s.bind_to_port(o.host, port)) {
    throw Error("serve: cannot listen on " + o.host + ":" + std::to_string(port) + " (in use?)");
  }
  std::atomic<bool> done{false};
  std::thread watcher([&s, &done, set] {
    const timespec tick{0, 200'000'000};
    while (!done.load()) {
      if (sigtimedwait(&set, nullptr, &tick) > 0) {
        s.stop();
        return;
      }
    }
  });
  on_listening(port);
  s.listen_after_bind();
  done = true;
  watcher.join();
}

}  // namespace debunch
