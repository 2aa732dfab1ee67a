#pragma once
// results.jsonl: one JSON object per evaluated row, one line each, appended
// and fsync'ed before the next row starts, so a run killed at any moment
// loses at most the row in progress; the report merges any number of them.
//
// Durability rules:
//  * a line is written with a single write(2) on an O_APPEND descriptor, then
//    fsync(2); the folder is fsync'ed once when the file is created;
//  * a torn last line (the process died inside write) is cut off when the log
//    is reopened, and ignored by readers;
//  * one writer per folder: an exclusive flock(2) on <dir>/.lock (released by
//    the kernel when the process dies, so a killed run never blocks its restart).
//
// Merging (union by row_id): the same row in two logs must agree (status,
// part, error, metric values, FPD features); an "ok" line supersedes a
// "failed" one (a row retried with --retry-failed, or in another shard);
// two disagreeing results are an InputError naming both places.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace bpc::eval {

using Json = nlohmann::ordered_json;

inline constexpr const char* kResultsFile = "results.jsonl";

class ResultsLog {
 public:
  // Creates dir if needed, locks it, reads the rows already there.
  explicit ResultsLog(const std::filesystem::path& dir);
  ~ResultsLog();
  ResultsLog(const ResultsLog&) = delete;
  ResultsLog& operator=(const ResultsLog&) = delete;

  const std::vector<Json>& existing() const { return existing_; }
  const std::filesystem::path& path() const { return path_; }
  // Appends one row (a JSON object with "row_id") durably.
  void append(const Json& row);

 private:
  std::filesystem::path path_;
  int fd_ = -1, lock_fd_ = -1;
  std::vector<Json> existing_;
};

// The rows of a results.jsonl (or of DIR/results.jsonl), in file order; a
// torn last line is skipped. InputError for a malformed line elsewhere.
std::vector<Json> read_results(const std::filesystem::path& file_or_dir);

// Union over several logs (rules above), sorted by (index, row_id).
std::vector<Json> merge_results(const std::vector<std::filesystem::path>& files_or_dirs);

}  // namespace bpc::eval
