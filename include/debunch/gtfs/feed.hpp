// A GTFS feed on disk: a .zip (read with libzip) or a folder of .txt files (model.md §10).
// Files are streamed, never loaded whole; sizes are checked against limits, and a zip
// entry that inflates far beyond its compressed size (a zip bomb) is refused.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "debunch/gtfs/csv.hpp"

namespace debunch::gtfs {

struct FeedLimits {
  uint64_t max_file_bytes = 4ULL << 30;  // one file, uncompressed
  double max_ratio = 200.0;              // uncompressed / compressed, for entries over 1 MiB
  CsvLimits csv;
};

class Feed {
 public:
  Feed(const std::filesystem::path& path, FeedLimits limits = {});
  ~Feed();
  Feed(const Feed&) = delete;
  Feed& operator=(const Feed&) = delete;

  bool has(const std::string& file) const;
  // A reader over `file` (e.g. "stops.txt"); an error naming the feed when it is missing.
  CsvReader open(const std::string& file) const;
  // Hex SHA-256 of the zip file, or of a folder's *.txt files (name, NUL, bytes, sorted by name).
  std::string sha256() const;
  const std::filesystem::path& path() const { return path_; }

 private:
  struct Zip;
  std::filesystem::path path_;
  FeedLimits limits_;
  std::unique_ptr<Zip> zip_;
};

}  // namespace debunch::gtfs

namespace debunch::gtfs {

// A reader over a plain CSV file (e.g. the --boardings file), with the same limits.
CsvReader open_csv_file(const std::filesystem::path& path, const FeedLimits& limits = {});

}  // namespace debunch::gtfs
