// Running the debunch executable from tests, and editing the files it reads.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <stdlib.h>

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>

namespace debunch::testing {

struct CliResult {
  int status = 0;       // exit code
  std::string output;   // stdout and stderr together
};

inline CliResult run_cli(const std::string& args) {
  const std::string cmd = std::string(DEBUNCH_CLI) + " " + args + " 2>&1";
  CliResult r;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return {-1, "popen failed"};
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int st = pclose(pipe);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

// This process's own directory under the system temp dir (mkdtemp: a unique name, so
// two test runs on one machine never touch each other's files; a forked child gets its
// own too); removed when the process exits normally.
inline std::filesystem::path process_temp_root() {
  struct Root {
    pid_t pid = -1;
    std::filesystem::path path;
    Root() = default;
    Root(const Root&) = delete;
    Root& operator=(const Root&) = delete;
    ~Root() {
      std::error_code ec;
      if (pid == getpid()) std::filesystem::remove_all(path, ec);
    }
  };
  static Root root;
  if (root.pid != getpid()) {
    std::string pattern = (std::filesystem::temp_directory_path() / "debunch-test-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    root.pid = getpid();
    root.path = pattern;
  }
  return root.path;
}

// A fresh, empty directory of this process for one test.
inline std::filesystem::path temp_dir(const std::string& name) {
  const auto dir = process_temp_root() / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// `text` with its first `from` replaced by `to`: a file damaged in one place. A `from`
// not in `text` fails the test (the damage would not be tested) and returns `text`.
inline std::string replaced_once(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

}  // namespace debunch::testing
