// GTFS-realtime in: a binary FeedMessage (proto/gtfs-realtime.proto) decoded
// into what `debunch serve` reads from it, without protobuf types, so that the service's
// headers do not need the generated code.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace debunch {

inline constexpr std::size_t kMaxFeedBody = 1024 * 1024;  // a FeedMessage larger than this: 413

// One FeedEntity as the service sees it.
struct FeedVehicle {
  std::string entity_id;
  bool deleted = false;
  bool has_vehicle = false;      // the entity carries a VehiclePosition
  bool has_trip_update = false;  // ... or a TripUpdate (not read: reported)
  std::string vehicle_id;        // VehicleDescriptor.id, else empty
  std::string vehicle_label;     // VehicleDescriptor.label, else empty
  std::optional<std::string> stop_id;
  int current_status = 2;        // VehicleStopStatus; IN_TRANSIT_TO when absent (the reference's default)
  std::optional<std::uint64_t> timestamp;  // POSIX s
  std::string route_id;          // TripDescriptor.route_id, else empty
};

struct Feed {
  std::string version;  // gtfs_realtime_version
  int incrementality = 0;
  std::optional<std::uint64_t> timestamp;
  std::vector<FeedVehicle> entities;
};

inline constexpr int kStoppedAt = 1;  // VehicleStopStatus STOPPED_AT

// Parses the bytes of a FeedMessage; throws ArrivalRefused (field "body" or
// "header.gtfs_realtime_version") naming what is wrong. Versions 1.x and 2.x are read.
Feed decode_feed(std::string_view bytes);

}  // namespace debunch
