// A streaming CSV reader for GTFS files (model.md §10): RFC 4180 quoting, CRLF or LF, a UTF-8
// byte order mark, no final newline, blank lines skipped, header names trimmed. Reads in
// chunks, so memory is one record plus one chunk whatever the file's size. Errors name the
// file, the line and the column.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace debunch::gtfs {

// Where the bytes of one file come from (a plain file, a zip entry, a string).
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  // Up to n bytes into dst; 0 at the end. Throws debunch::Error on a read error.
  virtual size_t read(char* dst, size_t n) = 0;
};

std::unique_ptr<ByteSource> string_source(std::string text);

struct CsvLimits {
  size_t max_record_bytes = 1u << 20;  // one record (line), quotes included
  size_t max_fields = 1000;            // per record
};

class CsvReader {
 public:
  // Reads the header. `file` names the file in messages (e.g. "stop_times.txt").
  CsvReader(std::unique_ptr<ByteSource> source, std::string file, CsvLimits limits = {});

  const std::vector<std::string>& header() const { return header_; }
  // The index of a column, or -1 when the file has no such column.
  int column(std::string_view name) const;
  // The index of a column the file must have; else an error naming the file.
  int required_column(std::string_view name) const;

  // Advances to the next record; false at the end of the file.
  bool next();
  // Field `col` of the current record ("" for col < 0 or a short record). Valid until next().
  std::string_view field(int col) const {
    return col >= 0 && static_cast<size_t>(col) < fields_.size() ? fields_[static_cast<size_t>(col)]
                                                                  : std::string_view();
  }
  size_t field_count() const { return fields_.size(); }
  size_t line() const { return line_; }  // line of the current record, from 1 (the header)
  const std::string& file() const { return file_; }

  // "FILE:LINE: column NAME: what" for the current record.
  [[noreturn]] void fail(int col, const std::string& what) const;

 private:
  bool read_record();     // fills fields_ with the next non-blank record
  bool fill(size_t& scan);  // more bytes; keeps [begin_, end_) and the scan offset valid
  [[noreturn]] void too_long() const;

  std::unique_ptr<ByteSource> source_;
  std::string file_;
  CsvLimits limits_;
  std::vector<char> buf_;
  size_t begin_ = 0, end_ = 0;
  bool eof_ = false, first_ = true;
  size_t line_ = 0, next_line_ = 1;
  std::vector<std::string> header_;
  std::vector<std::string_view> fields_;
};

// GTFS times "H:MM:SS" / "HH:MM:SS" (hours may pass 24, be one digit or space-padded) in
// seconds since noon minus 12 h; -1 for an empty field; -2 when malformed.
int parse_time(std::string_view text);

// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's days_from_civil).
long days_from_civil(int y, int m, int d);

// Leading and trailing spaces and tabs removed.
std::string_view trim(std::string_view s);

}  // namespace debunch::gtfs
