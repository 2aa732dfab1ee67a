#pragma once
// Small file helpers: whole-file reads and atomic writes (temp file + rename,
// so an interrupted run never leaves a partial output behind).
//
// Every reader of a user-named file goes through require_regular_file or
// read_file_bytes: directories, FIFOs, devices and sockets are refused by type
// before anything is read (a FIFO would block, a directory or a device has no
// meaningful size), with an InputError naming the path.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace bpc {

// Throws InputError naming `path` unless it exists and is a regular file (symbolic links
// are followed): "file not found", "is a directory, expected a file", "is a FIFO ...".
void require_regular_file(const std::filesystem::path& path);

// The whole file, read through a descriptor checked to be a regular file (opened
// non-blocking, so a FIFO swapped in after the check cannot block either). Files
// over max_bytes are refused (InputError) before any allocation.
constexpr uint64_t kMaxReadBytes = uint64_t(4) << 30;  // 4 GiB
std::vector<uint8_t> read_file_bytes(const std::filesystem::path& path, uint64_t max_bytes = kMaxReadBytes);
std::string read_file_text(const std::filesystem::path& path, uint64_t max_bytes = kMaxReadBytes);

// Checks that `path` can be written as a file: not a directory, FIFO, device or other
// non-regular file, not a dangling symbolic link, its parent not a file. Throws
// InputError naming the path and saying what is wrong.
void require_writable_file_path(const std::filesystem::path& path);

// Writes through a writer callback into "<path>.tmp-<pid>" then renames over path.
// The callback receives the temp path. On any exception the temp file is removed.
// The path is checked first (require_writable_file_path); a symbolic link to a regular
// file is written through (its target is replaced). Failures to create the folder or the
// file are InputErrors in plain words; a full disk is an Error (exit 1).
void write_atomically(const std::filesystem::path& path,
                      const std::function<void(const std::filesystem::path& tmp)>& writer);
void write_file_atomically(const std::filesystem::path& path, const void* data, size_t size);
void write_text_atomically(const std::filesystem::path& path, const std::string& text);

// Plain words for a failed system call on `path`: "permission denied", "no space left on
// the device", ... (strerror of `err`, lowercase). Raises InputError for problems with the
// path (permissions, missing folder, read-only file system, wrong kind of file) and Error
// for the rest (disk full, I/O error).
[[noreturn]] void throw_file_error(const std::filesystem::path& path, const std::string& doing, int err);

// sha256 of a file, lowercase hex.
std::string sha256_file(const std::filesystem::path& path);
std::string sha256_bytes(const void* data, size_t size);

}  // namespace bpc
