// RFC 4180 CSV reader.
#include "blendedpc/io/csv.hpp"

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"

namespace bpc::io {

size_t CsvTable::column(const std::string& name) const {
  for (size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return i;
  throw InputError(subject, "no column '" + name + "' in the header");
}

bool CsvTable::has_column(const std::string& name) const {
  for (auto& h : header)
    if (h == name) return true;
  return false;
}

const std::string& CsvTable::at(size_t r, const std::string& name) const { return rows.at(r).at(column(name)); }

CsvTable parse_csv(const std::string& text, const std::string& subject) {
  CsvTable t;
  t.subject = subject;
  size_t i = 0, n = text.size();
  if (n >= 3 && text.compare(0, 3, "\xEF\xBB\xBF") == 0) i = 3;
  size_t line = 1, record_line = 1;
  std::vector<std::string> record;
  std::string field;
  bool in_quotes = false, field_was_quoted = false, any_in_record = false;

  auto end_field = [&] {
    record.push_back(std::move(field));
    field.clear();
    field_was_quoted = false;
  };
  auto end_record = [&] {
    end_field();
    if (t.header.empty() && t.rows.empty() && !any_in_record && record.size() == 1 && record[0].empty()) {
      record.clear();  // leading blank line
      return;
    }
    if (record.size() == 1 && record[0].empty() && !any_in_record) {
      record.clear();  // blank line: skipped
      return;
    }
    if (t.header.empty()) {
      t.header = std::move(record);
    } else {
      if (record.size() != t.header.size())
        throw InputError(subject, "line " + std::to_string(record_line) + ": " + std::to_string(record.size()) +
                                      " fields, expected " + std::to_string(t.header.size()) + " (as the header)");
      t.rows.push_back(std::move(record));
    }
    record.clear();
    any_in_record = false;
  };

  while (i < n) {
    char c = text[i];
    if (in_quotes) {
      if (c == '"') {
        if (i + 1 < n && text[i + 1] == '"') {
          field += '"';
          i += 2;
          continue;
        }
        in_quotes = false;
        ++i;
        continue;
      }
      if (c == '\n') ++line;
      field += c;
      ++i;
      continue;
    }
    if (c == '"' && field.empty() && !field_was_quoted) {
      in_quotes = field_was_quoted = any_in_record = true;
      ++i;
    } else if (c == ',') {
      any_in_record = true;
      end_field();
      ++i;
    } else if (c == '\r' || c == '\n') {
      end_record();
      if (c == '\r' && i + 1 < n && text[i + 1] == '\n') ++i;
      ++i;
      ++line;
      record_line = line;
    } else {
      // A quote inside an unquoted field (or after a closing quote) is kept
      // literally, as Python's csv module does.
      any_in_record = true;
      field += c;
      ++i;
    }
  }
  if (in_quotes) throw InputError(subject, "line " + std::to_string(record_line) + ": unterminated quoted field");
  if (!field.empty() || !record.empty() || any_in_record) end_record();
  if (t.header.empty()) throw InputError(subject, "empty CSV: expected a header line");
  return t;
}

CsvTable read_csv(const std::filesystem::path& path) { return parse_csv(read_file_text(path), path.string()); }

}  // namespace bpc::io
