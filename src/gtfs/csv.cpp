// Streaming CSV reader for GTFS (model.md §10, robust reading).
#include "debunch/gtfs/csv.hpp"

#include <algorithm>
#include <cstring>

#include "debunch/common/error.hpp"

namespace debunch::gtfs {

namespace {

constexpr size_t kChunk = 256u << 10;

class StringSource final : public ByteSource {
 public:
  explicit StringSource(std::string text) : text_(std::move(text)) {}
  size_t read(char* dst, size_t n) override {
    const size_t k = std::min(n, text_.size() - pos_);
    std::memcpy(dst, text_.data() + pos_, k);
    pos_ += k;
    return k;
  }

 private:
  std::string text_;
  size_t pos_ = 0;
};

}  // namespace

std::unique_ptr<ByteSource> string_source(std::string text) {
  return std::make_unique<StringSource>(std::move(text));
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

long days_from_civil(int y, int m, int d) {
  y -= m <= 2;
  const int era = (y >= 0 ? y : y - 399) / 400;
  const int yoe = y - era * 400;
  const int doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const int doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return static_cast<long>(era) * 146097 + doe - 719468;
}

int parse_time(std::string_view text) {
  const std::string_view t = trim(text);
  if (t.empty()) return -1;
  // H+:MM:SS with 1 to 3 hour digits.
  const size_t c1 = t.find(':');
  if (c1 == std::string_view::npos || c1 == 0 || c1 > 3 || t.size() != c1 + 6 || t[c1 + 3] != ':') return -2;
  int h = 0;
  for (size_t i = 0; i < c1; ++i) {
    if (t[i] < '0' || t[i] > '9') return -2;
    h = h * 10 + (t[i] - '0');
  }
  auto two = [&](size_t at) {
    if (t[at] < '0' || t[at] > '9' || t[at + 1] < '0' || t[at + 1] > '9') return -1;
    return (t[at] - '0') * 10 + (t[at + 1] - '0');
  };
  const int m = two(c1 + 1), s = two(c1 + 4);
  if (m < 0 || s < 0 || m > 59 || s > 59) return -2;
  return h * 3600 + m * 60 + s;
}

CsvReader::CsvReader(std::unique_ptr<ByteSource> source, std::string file, CsvLimits limits)
    : source_(std::move(source)), file_(std::move(file)), limits_(limits),
      buf_(kChunk + limits.max_record_bytes + 1) {
  if (!read_record()) throw Error(file_ + ": empty file (a header line is required)");
  for (std::string_view f : fields_) header_.emplace_back(trim(f));
}

int CsvReader::column(std::string_view name) const {
  for (size_t i = 0; i < header_.size(); ++i)
    if (header_[i] == name) return static_cast<int>(i);
  return -1;
}

int CsvReader::required_column(std::string_view name) const {
  const int c = column(name);
  if (c < 0) throw Error(file_ + ":1: missing required column " + std::string(name));
  return c;
}

bool CsvReader::next() { return read_record(); }

void CsvReader::fail(int col, const std::string& what) const {
  std::string where = file_ + ":" + std::to_string(line_) + ": ";
  if (col >= 0 && static_cast<size_t>(col) < header_.size()) where += "column " + header_[static_cast<size_t>(col)] + ": ";
  throw Error(where + what);
}

void CsvReader::too_long() const {
  throw Error(file_ + ":" + std::to_string(next_line_) + ": record longer than " +
              std::to_string(limits_.max_record_bytes) + " bytes");
}

bool CsvReader::fill(size_t& scan) {
  if (eof_) return false;
  if (begin_ > 0) {  // keep the unfinished record at the front
    std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
    scan -= begin_;
    end_ -= begin_;
    begin_ = 0;
  }
  if (end_ > limits_.max_record_bytes) too_long();
  const size_t got = source_->read(buf_.data() + end_, buf_.size() - end_);
  if (got == 0) eof_ = true;
  end_ += got;
  return got > 0;
}

bool CsvReader::read_record() {
  for (;;) {
    // Find the end of the record: the first newline outside quotes.
    size_t scan = begin_;
    // 0: at a field's start, 1: in an unquoted field (a quote there is a character),
    // 2: in a quoted field, 3: just after a quote inside a quoted field.
    int state = 0;
    size_t newlines = 0;
    bool complete = false;
    while (!complete) {
      const char* p = buf_.data();
      while (scan < end_) {
        const char c = p[scan];
        if (c == '"') {
          state = state == 0 ? 2 : state == 2 ? 3 : state == 3 ? 2 : 1;
        } else if (c == ',') {
          if (state != 2) state = 0;
        } else if (c == '\n') {
          if (state != 2) {
            complete = true;
            break;
          }
          ++newlines;
        } else if (state != 2) {
          state = 1;
        }
        ++scan;
      }
      if (!complete && !fill(scan)) break;  // end of file
    }
    if (first_) {  // a UTF-8 byte order mark before the header
      first_ = false;
      if (end_ - begin_ >= 3 && std::memcmp(buf_.data() + begin_, "\xEF\xBB\xBF", 3) == 0) begin_ += 3;
    }
    if (!complete && scan == begin_) return false;
    if (scan - begin_ > limits_.max_record_bytes) too_long();
    line_ = next_line_;
    next_line_ += 1 + newlines;
    if (state == 2) {
      fields_.clear();
      fail(-1, "unterminated quoted field");
    }
    size_t rs = begin_, re = scan;
    begin_ = complete ? scan + 1 : scan;
    if (re > rs && buf_[re - 1] == '\r') --re;
    if (re == rs) continue;  // blank line

    // Split in place: quoted fields are unescaped into their own bytes (never longer).
    fields_.clear();
    char* b = buf_.data();
    size_t p = rs;
    for (;;) {
      if (fields_.size() >= limits_.max_fields) fail(-1, "more than " + std::to_string(limits_.max_fields) + " fields");
      if (p < re && b[p] == '"') {
        const size_t start = p;
        size_t w = p, r = p + 1;
        for (;;) {
          if (r >= re) fail(static_cast<int>(fields_.size()), "unterminated quoted field");
          if (b[r] == '"') {
            if (r + 1 < re && b[r + 1] == '"') {
              b[w++] = '"';
              r += 2;
            } else {
              ++r;
              break;
            }
          } else {
            b[w++] = b[r++];
          }
        }
        while (r < re && (b[r] == ' ' || b[r] == '\t')) ++r;  // spaces after the closing quote
        if (r < re && b[r] != ',')
          fail(static_cast<int>(fields_.size()), "text after the closing quote of a quoted field");
        fields_.emplace_back(b + start, w - start);
        p = r;
      } else {
        const void* comma = p < re ? std::memchr(b + p, ',', re - p) : nullptr;
        const size_t c = comma ? static_cast<size_t>(static_cast<const char*>(comma) - b) : re;
        fields_.emplace_back(b + p, c - p);
        p = c;
      }
      if (p >= re) break;
      ++p;  // the comma
      if (p == re) {
        fields_.emplace_back();
        break;
      }
    }
    return true;
  }
}

}  // namespace debunch::gtfs
