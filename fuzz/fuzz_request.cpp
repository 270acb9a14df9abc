// libFuzzer target: request bodies of `debunch serve` (POST /v1/lines/{line}/arrivals)
// through the Service, on the training scenario, with state kept across inputs.
// Every reply must be JSON with a 2xx/4xx status; an accepted arrival gives finite numbers
// and forces within their ranges, and the same body again (a retry) the same reply.
// Run: fuzz/run.sh request SECONDS (builds build-fuzz).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "debunch/serve/service.hpp"

namespace {

[[noreturn]] void violation(const std::string& what, const std::string& body) {
  std::fprintf(stderr, "fuzz_request: invariant violated: %s\nbody: %s\n", what.c_str(), body.c_str());
  std::abort();
}

debunch::Service& service() {
  static std::unique_ptr<debunch::Service> s = [] {
    std::string tmpl = (std::filesystem::temp_directory_path() / "debunch-fuzz-request-XXXXXX").string();
    if (mkdtemp(tmpl.data()) == nullptr) std::abort();
    debunch::ServeConfig c;
    c.lines = {{"a", "beijing-line-16-train"}};
    c.controller = "headway";
    c.db = std::filesystem::path(tmpl) / "fuzz.db";
    c.token = "t";
    c.durable = false;
    return std::make_unique<debunch::Service>(c);
  }();
  return *s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string body(reinterpret_cast<const char*>(data), size);
  debunch::Service& s = service();
  const debunch::Reply r = s.post_arrival("a", body, "Bearer t");
  const auto j = nlohmann::json::parse(r.body, nullptr, false);
  if (!j.is_object()) violation("reply is not a JSON object: " + r.body, body);
  if (r.status != 200) {
    if (r.status != 400 && r.status != 409 && r.status != 413) violation("status " + std::to_string(r.status), body);
    if (!j.contains("error") || !j["error"].is_string()) violation("error reply without a message", body);
    return 0;
  }
  for (const char* key : {"hold", "signal", "cruise", "depart_at", "headway", "schedule_deviation",
                          "weighted_headway_deviation", "dwell", "speed_advice"}) {
    if (!j.contains(key) || !j[key].is_number() || !std::isfinite(j[key].get<double>())) {
      violation(std::string("non-finite or missing ") + key, body);
    }
  }
  const double hold = j["hold"].get<double>();
  if (hold < 0.0 || hold > 20.0) violation("hold outside [0, b_max]", body);
  if (s.post_arrival("a", body, "Bearer t").body != r.body) violation("a retry got another reply", body);
  return 0;
}
