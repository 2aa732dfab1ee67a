// results.jsonl: durable appends, torn-line recovery, merging (results.hpp).
#include "blendedpc/eval/results.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <map>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/core/json.hpp"

namespace bpc::eval {

namespace fs = std::filesystem;

namespace {

std::string sys_error(const std::string& what) { return what + ": " + std::strerror(errno); }

fs::path results_path(const fs::path& file_or_dir) {
  return fs::is_directory(file_or_dir) ? file_or_dir / kResultsFile : file_or_dir;
}

// Parses the complete lines of a log; `complete` = bytes up to the last '\n'.
std::vector<Json> parse_lines(const std::string& text, const std::string& subject, size_t* complete) {
  std::vector<Json> rows;
  size_t start = 0, line_no = 0;
  *complete = 0;
  while (start < text.size()) {
    size_t nl = text.find('\n', start);
    if (nl == std::string::npos) break;  // torn last line
    ++line_no;
    std::string line = text.substr(start, nl - start);
    start = nl + 1;
    *complete = start;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    Json j;
    try {
      check_json_depth(line, subject, "line " + std::to_string(line_no));
      j = Json::parse(line);
    } catch (const std::exception& e) {
      throw InputError(subject, "line " + std::to_string(line_no) + " is not JSON: " + e.what());
    }
    if (!j.is_object() || !j.contains("row_id") || !j["row_id"].is_string())
      throw InputError(subject, "line " + std::to_string(line_no) + " has no \"row_id\"");
    rows.push_back(std::move(j));
  }
  return rows;
}

void fsync_dir(const fs::path& dir) {
  int d = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (d >= 0) {
    ::fsync(d);
    ::close(d);
  }
}

// What two results of one row must agree on.
std::string fingerprint(const Json& j) {
  Json f;
  for (const char* k : {"status", "part", "error", "metrics", "fpd_features"})
    if (j.contains(k)) f[k] = j[k];
  return f.dump();
}

bool is_ok(const Json& j) { return j.value("status", "") == "ok"; }

// Adds `row` (from `where`) to the union.
void merge_into(std::map<std::string, std::pair<Json, std::string>>& by_id, Json row, const std::string& where) {
  const std::string id = row["row_id"].get<std::string>();
  auto it = by_id.find(id);
  if (it == by_id.end()) {
    by_id.emplace(id, std::make_pair(std::move(row), where));
    return;
  }
  Json& old = it->second.first;
  if (fingerprint(old) == fingerprint(row)) return;
  if (is_ok(row) && !is_ok(old)) {
    it->second = {std::move(row), where};
    return;
  }
  if (!is_ok(row) && is_ok(old)) return;
  if (!is_ok(row) && !is_ok(old)) return;  // two failures: keep the first, the row is failed either way
  throw InputError(where, "row " + id + " disagrees with its result in " + it->second.second +
                              " (same row, different results: were the runs made with different options or models?)");
}

}  // namespace

ResultsLog::ResultsLog(const fs::path& dir) {
  fs::create_directories(dir);
  path_ = dir / kResultsFile;
  fs::path lock = dir / ".lock";
  lock_fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd_ < 0) throw Error(lock.string(), sys_error("cannot open the lock file"));
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(lock_fd_);
    lock_fd_ = -1;
    throw InputError(dir.string(), "another blendedpc eval is writing to this folder (give each shard its own --out)");
  }
  const bool existed = fs::exists(path_);
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw Error(path_.string(), sys_error("cannot open"));
  std::string text = read_file_text(path_);
  size_t complete = 0;
  existing_ = parse_lines(text, path_.string(), &complete);
  if (complete < text.size()) {
    // A torn line from a killed run: cut it off so the next append starts a line.
    if (::ftruncate(fd_, static_cast<off_t>(complete)) != 0) throw Error(path_.string(), sys_error("cannot truncate"));
    ::fsync(fd_);
  }
  if (!existed) fsync_dir(dir);
}

ResultsLog::~ResultsLog() {
  if (fd_ >= 0) ::close(fd_);
  if (lock_fd_ >= 0) ::close(lock_fd_);  // releases the flock
}

void ResultsLog::append(const Json& row) {
  std::string line = row.dump() + "\n";  // dump() escapes newlines: one row, one line
  const char* p = line.data();
  size_t left = line.size();
  while (left > 0) {
    ssize_t w = ::write(fd_, p, left);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw Error(path_.string(), sys_error("write failed"));
    }
    p += w;
    left -= size_t(w);
  }
  if (::fsync(fd_) != 0) throw Error(path_.string(), sys_error("fsync failed"));
}

std::vector<Json> read_results(const fs::path& file_or_dir) {
  fs::path p = results_path(file_or_dir);
  if (!fs::exists(p)) throw InputError(p.string(), "no results file here");
  size_t complete = 0;
  return parse_lines(read_file_text(p), p.string(), &complete);
}

std::vector<Json> merge_results(const std::vector<fs::path>& files_or_dirs) {
  std::map<std::string, std::pair<Json, std::string>> by_id;
  for (const auto& f : files_or_dirs) {
    const std::string where = results_path(f).string();
    for (auto& row : read_results(f)) merge_into(by_id, std::move(row), where);
  }
  std::vector<Json> rows;
  rows.reserve(by_id.size());
  for (auto& [id, v] : by_id) rows.push_back(std::move(v.first));
  std::stable_sort(rows.begin(), rows.end(), [](const Json& a, const Json& b) {
    int64_t ia = a.value("index", int64_t(-1)), ib = b.value("index", int64_t(-1));
    if (ia != ib) return ia < ib;
    return a["row_id"].get<std::string>() < b["row_id"].get<std::string>();
  });
  return rows;
}

}  // namespace bpc::eval
