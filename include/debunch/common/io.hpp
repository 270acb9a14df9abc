// Small file helpers shared by every writer: atomic writes and exact number formatting.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace debunch {

// Writes `content` to `path` through a temporary file in the same directory and a rename,
// so a reader never sees a half-written file. Creates the parent directories.
void write_file_atomic(const std::filesystem::path& path, const std::string& content);

// Reads a whole file; throws debunch::Error naming it when it cannot be read.
std::string read_file(const std::filesystem::path& path);

// The items of a comma-separated list (--controllers, --strategies, --hidden, Python's
// strategies="..."), each trimmed of spaces; empty items are kept ("a,,b" has three), so
// the caller decides whether one is an error. Every such list is split here.
std::vector<std::string> split_list(std::string_view text);

// Shortest text that reads back to the same double ("%.17g" trimmed: std::to_chars).
std::string format_double(double x);

// `s` quoted for a POSIX shell ('...').
std::string shell_quote(const std::string& s);

// Runs a shell command; its exit status, or -1 when it did not exit normally.
int run_command(const std::string& cmd);

}  // namespace debunch
