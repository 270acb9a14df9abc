// libFuzzer target: GTFS-realtime bodies of `debunch serve` (POST /v1/lines/{line}/gtfs-rt)
// through the Service, on the imported line usf-bullrunner-d (stop ids, route D,
// t = 0 at 07:00 UTC), with state kept across inputs. Every reply must be JSON with a
// 200/400 status; a 200 has one entry per entity, each with a known result, and the
// decisions' numbers are finite; the same body again makes no new decision (a repeated
// feed is retries, dwelling buses and the same refusals).
// Run: fuzz/run.sh gtfs_rt SECONDS (builds build-fuzz).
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

[[noreturn]] void violation(const std::string& what, const std::string& reply) {
  std::fprintf(stderr, "fuzz_gtfs_rt: invariant violated: %s\nreply: %s\n", what.c_str(), reply.c_str());
  std::abort();
}

debunch::Service& service() {
  static std::unique_ptr<debunch::Service> s = [] {
    std::string tmpl = (std::filesystem::temp_directory_path() / "debunch-fuzz-gtfs-rt-XXXXXX").string();
    if (mkdtemp(tmpl.data()) == nullptr) std::abort();
    debunch::ServeConfig c;
    c.lines = {{"d", "usf-bullrunner-d"}};
    c.controller = "headway";
    c.db = std::filesystem::path(tmpl) / "fuzz.db";
    c.token = "t";
    c.durable = false;
    c.timezone = "UTC";
    return std::make_unique<debunch::Service>(c);
  }();
  return *s;
}

long long check(const debunch::Reply& r) {
  const auto j = nlohmann::json::parse(r.body, nullptr, false);
  if (!j.is_object()) violation("reply is not a JSON object", r.body);
  if (r.status != 200) {
    if (r.status != 400) violation("status " + std::to_string(r.status), r.body);
    if (!j.contains("error") || !j["error"].is_string()) violation("error reply without a message", r.body);
    return -1;
  }
  const auto& results = j.at("results");
  if (!results.is_array() || results.size() != j.at("entities").get<std::size_t>()) violation("one entry per entity", r.body);
  long long decisions = 0;
  for (const auto& e : results) {
    const std::string result = e.at("result").get<std::string>();
    if (result == "decision") ++decisions;
    if (result == "decision" || result == "retry" || result == "dwelling") {
      const auto& d = e.at("decision");
      for (const char* key : {"hold", "signal", "cruise", "depart_at", "headway", "time", "speed_advice"}) {
        if (!d.at(key).is_number() || !std::isfinite(d.at(key).get<double>())) {
          violation(std::string("non-finite or missing ") + key, r.body);
        }
      }
    } else if (result == "skipped" || result == "refused") {
      if (!e.at("reason").is_string()) violation("a skipped entity without a reason", r.body);
    } else {
      violation("unknown result " + result, r.body);
    }
  }
  if (decisions != j.at("decisions").get<long long>()) violation("decisions miscounted", r.body);
  return decisions;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string body(reinterpret_cast<const char*>(data), size);
  debunch::Service& s = service();
  const long long first = check(s.post_gtfs_rt("d", body, "application/x-protobuf", "Bearer t"));
  const long long again = check(s.post_gtfs_rt("d", body, "application/x-protobuf", "Bearer t"));
  if (first >= 0 && again != 0) violation("the same feed again made " + std::to_string(again) + " decisions", body);
  return 0;
}
