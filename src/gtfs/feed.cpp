// GTFS feed access: zip (libzip) or folder, with input limits (model.md §10).
#include "debunch/gtfs/feed.hpp"

#include <openssl/evp.h>
#include <zip.h>

#include <algorithm>
#include <cstdio>
#include <vector>

#include "debunch/common/error.hpp"

namespace debunch::gtfs {

namespace fs = std::filesystem;

namespace {

std::string too_big(const std::string& name, uint64_t limit) {
  return name + ": larger than the input limit of " + std::to_string(limit) + " bytes";
}

class FileSource final : public ByteSource {
 public:
  FileSource(const fs::path& path, std::string name, uint64_t limit) : name_(std::move(name)), limit_(limit) {
    f_ = std::fopen(path.c_str(), "rb");
    if (!f_) throw Error(name_ + ": cannot open file");
  }
  ~FileSource() override { std::fclose(f_); }
  FileSource(const FileSource&) = delete;
  FileSource& operator=(const FileSource&) = delete;
  size_t read(char* dst, size_t n) override {
    const size_t got = std::fread(dst, 1, n, f_);
    if (got == 0 && std::ferror(f_)) throw Error(name_ + ": read failed");
    total_ += got;
    if (total_ > limit_) throw Error(too_big(name_, limit_));
    return got;
  }

 private:
  std::FILE* f_ = nullptr;
  std::string name_;
  uint64_t limit_, total_ = 0;
};

class ZipSource final : public ByteSource {
 public:
  ZipSource(zip_file_t* f, std::string name, uint64_t limit) : f_(f), name_(std::move(name)), limit_(limit) {}
  ~ZipSource() override { zip_fclose(f_); }
  ZipSource(const ZipSource&) = delete;
  ZipSource& operator=(const ZipSource&) = delete;
  size_t read(char* dst, size_t n) override {
    const zip_int64_t got = zip_fread(f_, dst, n);
    if (got < 0) throw Error(name_ + ": cannot inflate zip entry: " + zip_file_strerror(f_));
    total_ += static_cast<uint64_t>(got);
    // The declared size may lie: count what actually comes out.
    if (total_ > limit_) throw Error(too_big(name_, limit_) + " (zip bomb?)");
    return static_cast<size_t>(got);
  }

 private:
  zip_file_t* f_;
  std::string name_;
  uint64_t limit_, total_ = 0;
};

}  // namespace

struct Feed::Zip {
  zip_t* z = nullptr;
  ~Zip() {
    if (z) zip_discard(z);
  }
  // The entry's index: the exact name, else the same base name in a subfolder.
  zip_int64_t find(const std::string& file) const {
    const zip_int64_t i = zip_name_locate(z, file.c_str(), 0);
    if (i >= 0) return i;
    const zip_int64_t n = zip_get_num_entries(z, 0);
    for (zip_int64_t k = 0; k < n; ++k) {
      const char* name = zip_get_name(z, static_cast<zip_uint64_t>(k), 0);
      if (name && fs::path(name).filename() == file) return k;
    }
    return -1;
  }
};

Feed::Feed(const fs::path& path, FeedLimits limits) : path_(path), limits_(limits) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return;
  if (!fs::exists(path, ec)) throw Error(path.string() + ": no such feed (a .zip file or a folder)");
  int err = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_RDONLY, &err);
  if (!z) {
    zip_error_t e;
    zip_error_init_with_code(&e, err);
    const std::string why = zip_error_strerror(&e);
    zip_error_fini(&e);
    throw Error(path.string() + ": not a readable zip file: " + why);
  }
  zip_ = std::make_unique<Zip>();
  zip_->z = z;
}

Feed::~Feed() = default;

bool Feed::has(const std::string& file) const {
  if (zip_) return zip_->find(file) >= 0;
  std::error_code ec;
  return fs::is_regular_file(path_ / file, ec);
}

CsvReader Feed::open(const std::string& file) const {
  const std::string& name = file;
  if (!has(file)) throw Error(path_.filename().string() + ": missing required file " + file);
  if (!zip_) {
    std::error_code ec;
    const uint64_t size = fs::file_size(path_ / file, ec);
    if (!ec && size > limits_.max_file_bytes) throw Error(too_big(name, limits_.max_file_bytes));
    return CsvReader(std::make_unique<FileSource>(path_ / file, name, limits_.max_file_bytes), name, limits_.csv);
  }
  const zip_int64_t i = zip_->find(file);
  zip_stat_t st;
  zip_stat_init(&st);
  if (zip_stat_index(zip_->z, static_cast<zip_uint64_t>(i), 0, &st) != 0)
    throw Error(name + ": cannot read zip entry");
  if ((st.valid & ZIP_STAT_SIZE) && st.size > limits_.max_file_bytes)
    throw Error(too_big(name, limits_.max_file_bytes) + " uncompressed (zip bomb?)");
  if ((st.valid & ZIP_STAT_SIZE) && (st.valid & ZIP_STAT_COMP_SIZE) && st.size > (1u << 20) &&
      static_cast<double>(st.size) > limits_.max_ratio * static_cast<double>(std::max<zip_uint64_t>(st.comp_size, 1)))
    throw Error(name + ": inflates from " + std::to_string(st.comp_size) + " to " + std::to_string(st.size) +
                " bytes, more than " + std::to_string(static_cast<int>(limits_.max_ratio)) +
                " times (zip bomb?); refused");
  zip_file_t* f = zip_fopen_index(zip_->z, static_cast<zip_uint64_t>(i), 0);
  if (!f) throw Error(name + ": cannot open zip entry: " + zip_strerror(zip_->z));
  // Never more than the declared size either.
  const uint64_t limit = (st.valid & ZIP_STAT_SIZE) ? std::min<uint64_t>(st.size, limits_.max_file_bytes)
                                                    : limits_.max_file_bytes;
  return CsvReader(std::make_unique<ZipSource>(f, name, limit), name, limits_.csv);
}

CsvReader open_csv_file(const fs::path& path, const FeedLimits& limits) {
  std::error_code ec;
  const std::string name = path.string();
  if (!fs::is_regular_file(path, ec)) throw Error(name + ": no such file");
  if (fs::file_size(path, ec) > limits.max_file_bytes) throw Error(too_big(name, limits.max_file_bytes));
  return CsvReader(std::make_unique<FileSource>(path, name, limits.max_file_bytes), name, limits.csv);
}

std::string Feed::sha256() const {
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr);
  std::vector<char> buf(1u << 16);
  auto add_file = [&](const fs::path& p) {
    std::FILE* f = std::fopen(p.c_str(), "rb");
    if (!f) {
      EVP_MD_CTX_free(ctx);
      throw Error(p.filename().string() + ": cannot open file");
    }
    size_t got = 0;
    while ((got = std::fread(buf.data(), 1, buf.size(), f)) > 0) EVP_DigestUpdate(ctx, buf.data(), got);
    std::fclose(f);
  };
  if (zip_) {
    add_file(path_);
  } else {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(path_))
      if (e.is_regular_file() && e.path().extension() == ".txt") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const fs::path& p : files) {
      const std::string n = p.filename().string();
      EVP_DigestUpdate(ctx, n.data(), n.size() + 1);  // with its NUL
      add_file(p);
    }
  }
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx, md, &len);
  EVP_MD_CTX_free(ctx);
  std::string hex;
  char two[3];
  for (unsigned int i = 0; i < len; ++i) {
    std::snprintf(two, sizeof two, "%02x", md[i]);
    hex += two;
  }
  return hex;
}

}  // namespace debunch::gtfs
