// Decoding a GTFS-realtime FeedMessage (proto/gtfs-realtime.proto) into the
// protobuf-free Feed of gtfs_rt.hpp.
#include "debunch/serve/gtfs_rt.hpp"

#include <cctype>
#include <climits>

#include "debunch/sim/live_corridor.hpp"
#include "gtfs-realtime.pb.h"

namespace debunch {

namespace {
// "1.0", "2.0", "2.1", ...: a major version 1 or 2, then optionally a dot and digits.
bool readable_version(const std::string& v) {
  if (v.empty() || (v[0] != '1' && v[0] != '2')) return false;
  if (v.size() == 1) return true;
  if (v[1] != '.' || v.size() == 2) return false;
  for (std::size_t i = 2; i < v.size(); ++i) {
    if (std::isdigit(static_cast<unsigned char>(v[i])) == 0) return false;
  }
  return true;
}

std::string quoted(const std::string& s) {
  constexpr std::size_t kShown = 40;
  return "\"" + (s.size() > kShown ? s.substr(0, kShown) + "..." : s) + "\"";
}
}  // namespace

Feed decode_feed(std::string_view bytes) {
  if (bytes.size() > static_cast<std::size_t>(INT_MAX)) throw ArrivalRefused("body", "the body is too large", false);
  transit_realtime::FeedMessage m;
  // Partial: a missing required field is named below rather than failing the whole parse.
  if (!m.ParsePartialFromArray(bytes.data(), static_cast<int>(bytes.size()))) {
    std::string hint;
    const auto first = bytes.find_first_not_of(" \t\r\n");
    if (first != std::string_view::npos && (bytes[first] == '{' || bytes[first] == '[')) {
      hint = " (it looks like JSON: JSON arrivals go to POST /v1/lines/{line}/arrivals)";
    }
    throw ArrivalRefused("body",
                         "the body is not a binary GTFS-realtime FeedMessage: the protocol buffer does not parse" + hint,
                         false);
  }
  if (!m.has_header()) {
    throw ArrivalRefused("header", "the FeedMessage has no header (FeedHeader is required)", false);
  }
  const transit_realtime::FeedHeader& h = m.header();
  if (!h.has_gtfs_realtime_version()) {
    throw ArrivalRefused("header.gtfs_realtime_version", "header.gtfs_realtime_version is missing", false);
  }
  Feed feed;
  feed.version = h.gtfs_realtime_version();
  if (!readable_version(feed.version)) {
    throw ArrivalRefused("header.gtfs_realtime_version",
                         "header.gtfs_realtime_version " + quoted(feed.version) + " is not read here (1.0 and 2.0 are)",
                         false);
  }
  feed.incrementality = static_cast<int>(h.incrementality());
  if (h.has_timestamp()) feed.timestamp = h.timestamp();
  feed.entities.reserve(static_cast<std::size_t>(m.entity_size()));
  for (const transit_realtime::FeedEntity& e : m.entity()) {
    FeedVehicle v;
    v.entity_id = e.id();
    v.deleted = e.is_deleted();
    v.has_trip_update = e.has_trip_update();
    v.has_vehicle = e.has_vehicle();
    if (v.has_vehicle) {
      const transit_realtime::VehiclePosition& p = e.vehicle();
      if (p.has_vehicle()) {
        v.vehicle_id = p.vehicle().id();
        v.vehicle_label = p.vehicle().label();
      }
      if (p.has_stop_id()) v.stop_id = p.stop_id();
      v.current_status = static_cast<int>(p.current_status());
      if (p.has_timestamp()) v.timestamp = p.timestamp();
      if (p.has_trip()) v.route_id = p.trip().route_id();
    }
    feed.entities.push_back(std::move(v));
  }
  return feed;
}

}  // namespace debunch
