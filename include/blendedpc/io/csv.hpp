#pragma once
// A small RFC 4180 CSV reader (ShapeTalk / l-ShapeTalk CSVs): comma separated,
// fields optionally in double quotes, "" inside quotes is one quote, quoted
// fields may hold commas and line breaks; CRLF or LF line ends; a UTF-8 BOM is
// skipped. Columns are looked up by header name because the real files order
// their last columns differently.
#include <filesystem>
#include <string>
#include <vector>

namespace bpc::io {

struct CsvTable {
  std::string subject;  // file name (or "<text>") for error messages
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;  // every row has header.size() fields

  // Index of a column by exact header name; InputError naming the file and
  // the column when absent.
  size_t column(const std::string& name) const;
  bool has_column(const std::string& name) const;
  // rows[r][column(name)]
  const std::string& at(size_t r, const std::string& name) const;
};

// Parses CSV text. The first record is the header. A record whose field count
// differs from the header's is an InputError naming `subject` and the line.
// An unterminated quoted field is an InputError too.
CsvTable parse_csv(const std::string& text, const std::string& subject = "<text>");
CsvTable read_csv(const std::filesystem::path& path);

}  // namespace bpc::io
