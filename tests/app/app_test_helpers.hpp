// Helpers for tests that write files and run the real `biasreg` program.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cstdlib>
#include <initializer_list>
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace biasreg::test {

/// A fresh directory under the system temp dir, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "biasreg-test-XXXXXX").string();
    path_ = ::mkdtemp(pattern.data());
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  const std::filesystem::path& path() const { return path_; }
  std::string write(const std::string& name, const std::string& text) const {
    const auto file = path_ / name;
    std::ofstream(file) << text;
    return file.string();
  }

 private:
  std::filesystem::path path_;
};

/// The comma-separated fields of a CSV line (a trailing empty one too).
inline std::vector<std::string> fields_of(const std::string& line) {
  std::vector<std::string> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(line.substr(start, comma == std::string::npos ? std::string::npos
                                                                   : comma - start));
    if (comma == std::string::npos) return fields;
    start = comma + 1;
  }
}

inline std::string read_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct ProgramResult {
  int status;
  std::string out;
  std::string err;
};

/// Runs `biasreg ARGS` (ARGS already shell-quoted) in `dir`.
inline ProgramResult run_biasreg(const std::string& args, const TempDir& dir) {
  const auto out = dir.path() / "stdout.txt";
  const auto err = dir.path() / "stderr.txt";
  const std::string command = "cd '" + dir.path().string() + "' && '" + BIASREG_EXE + "' " + args +
                              " > '" + out.string() + "' 2> '" + err.string() + "'";
  const int raw = std::system(command.c_str());
  ProgramResult r{WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, read_file(out), read_file(err)};
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return r;
}

/// An estimate's JSON without its "provenance" (which names its input file
/// and the time of the call): the answer alone.
inline std::string without_provenance(const std::string& json) {
  auto doc = nlohmann::ordered_json::parse(json);
  doc.erase("provenance");
  return doc.dump(2);
}

/// summary.json without its timing fields (they alone may differ between runs).
inline std::string untimed_summary(const std::string& json) {
  auto doc = nlohmann::json::parse(json);
  doc.erase("seconds");
  doc.erase("trials_per_second");
  for (const char* made : {"threads", "processes", "date", "host"}) {  // how, when, where
    if (doc.contains("provenance")) doc["provenance"].erase(made);
  }
  for (auto& s : doc["scenarios"]) {
    s.erase("seconds");
    for (auto& [name, e] : s["estimators"].items()) {
      e.erase("seconds");
      e.erase("us_per_report");
    }
  }
  return doc.dump();
}

/// `biasreg run CONFIG --trials N` at 1 thread into DIR/one and at `threads`
/// into DIR/two: the same summary (but its timings) and the same bytes of
/// each of `files` in the scenario's folder.
inline void expect_thread_count_independent(const TempDir& dir, const std::string& config,
                                            int trials, int threads, const std::string& scenario,
                                            std::initializer_list<const char*> files) {
  const std::string args =
      "run '" + config + "' --trials " + std::to_string(trials) + " --out ";
  const ProgramResult one = run_biasreg(args + "one --threads 1", dir);
  ASSERT_EQ(one.status, 0) << one.err;
  const ProgramResult two = run_biasreg(args + "two --threads " + std::to_string(threads), dir);
  ASSERT_EQ(two.status, 0) << two.err;
  EXPECT_EQ(untimed_summary(read_file(dir.path() / "one" / "summary.json")),
            untimed_summary(read_file(dir.path() / "two" / "summary.json")));
  for (const char* file : files) {
    const std::string a = read_file(dir.path() / "one" / scenario / file);
    EXPECT_FALSE(a.empty()) << file;
    EXPECT_EQ(a, read_file(dir.path() / "two" / scenario / file)) << file;
  }
}

/// `biasreg run` and `biasreg simulate` of a config text written to
/// DIR/bad.toml: exit 2 with one line naming the file and `expect`, and no
/// output written.
inline void expect_refused_before_any_trial(const TempDir& dir, const std::string& text,
                                            const std::string& expect) {
  const std::string path = dir.write("bad.toml", text);
  for (const char* command : {"run", "simulate"}) {
    const ProgramResult r = run_biasreg(std::string(command) + " '" + path + "' --out out", dir);
    EXPECT_EQ(r.status, 2) << command << ": " << r.err;
    EXPECT_NE(r.err.find(expect), std::string::npos) << command << ": " << r.err;
    EXPECT_NE(r.err.find("bad.toml:"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "out")) << command;
  }
}

/// configs/NAME of the source tree.
inline std::string config_path(const std::string& name) {
  return (std::filesystem::path(BIASREG_SOURCE_DIR) / "configs" / name).string();
}

/// The paper config with the given text substituted for a line, for bad-config tests.
inline std::string paper_config() {
  return read_file(std::filesystem::path(BIASREG_SOURCE_DIR) / "configs" / "paper.toml");
}

}  // namespace biasreg::test
