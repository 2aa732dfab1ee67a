#pragma once
// Small file helpers: whole-file reads and atomic writes (temp file + rename,
// so an interrupted run never leaves a partial output behind).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace bpc {

std::vector<uint8_t> read_file_bytes(const std::filesystem::path& path);
std::string read_file_text(const std::filesystem::path& path);

// Writes through a writer callback into "<path>.tmp-<pid>" then renames over path.
// The callback receives the temp path. On any exception the temp file is removed.
void write_atomically(const std::filesystem::path& path,
                      const std::function<void(const std::filesystem::path& tmp)>& writer);
void write_file_atomically(const std::filesystem::path& path, const void* data, size_t size);
void write_text_atomically(const std::filesystem::path& path, const std::string& text);

// sha256 of a file, lowercase hex.
std::string sha256_file(const std::filesystem::path& path);
std::string sha256_bytes(const void* data, size_t size);

}  // namespace bpc
