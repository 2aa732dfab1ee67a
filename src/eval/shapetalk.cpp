// ShapeTalk CSV rows, selection, part column, shape paths, shards.
#include "blendedpc/eval/shapetalk.hpp"

#include <algorithm>
#include <cctype>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/core/strings.hpp"
#include "blendedpc/io/csv.hpp"
#include "blendedpc/segment/parts.hpp"

namespace bpc::eval {

namespace fs = std::filesystem;

namespace {

std::string trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

std::string cell_or_empty(const io::CsvTable& t, size_t r, const std::string& name) {
  return t.has_column(name) ? t.rows[r][t.column(name)] : std::string();
}

}  // namespace

std::string stable_row_id(const std::string& csv_name, int64_t csv_row, const std::string& source_uid,
                          const std::string& utterance) {
  std::string stem = fs::path(csv_name).stem().string();
  std::string uid = source_uid;
  for (auto& c : uid)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) c = '_';
  std::string h = sha256_bytes(utterance.data(), utterance.size()).substr(0, 8);
  return stem + "." + std::to_string(csv_row) + "." + uid + "." + h;
}

namespace {
std::vector<ShapeTalkRow> rows_of_table(const io::CsvTable& t, const std::string& name,
                                        const std::string& prompt_column, const std::string& split_column) {
  // column() throws InputError naming the file and the column.
  const size_t c_uid = t.column("source_uid");
  const size_t c_class = t.column("source_object_class");
  const size_t c_prompt = t.column(prompt_column);
  std::vector<ShapeTalkRow> rows;
  rows.reserve(t.rows.size());
  for (size_t r = 0; r < t.rows.size(); ++r) {
    ShapeTalkRow row;
    row.csv = name;
    row.csv_row = static_cast<int64_t>(r);
    row.source_uid = trim(t.rows[r][c_uid]);
    row.source_class = trim(t.rows[r][c_class]);
    row.target_class = trim(cell_or_empty(t, r, "target_object_class"));
    row.prompt = t.rows[r][c_prompt];
    row.split = trim(cell_or_empty(t, r, split_column));
    row.utterance = cell_or_empty(t, r, "utterance");
    row.utterance_spelled = cell_or_empty(t, r, "utterance_spelled");
    row.utterance_llama3 = cell_or_empty(t, r, "utterance_llama3");
    row.part_keywords = cell_or_empty(t, r, "part_keywords");
    row.part_manually = cell_or_empty(t, r, "part_manually");
    row.part_llama3 = cell_or_empty(t, r, "part_llama3");
    // The hash covers the raw utterance (or the prompt where a file has no
    // `utterance` column) so that two utterances about one shape differ.
    row.row_id = stable_row_id(name, row.csv_row, row.source_uid, row.utterance.empty() ? row.prompt : row.utterance);
    rows.push_back(std::move(row));
  }
  return rows;
}
}  // namespace

std::vector<ShapeTalkRow> read_shapetalk_csv(const fs::path& path, const std::string& prompt_column,
                                             const std::string& split_column) {
  return rows_of_table(io::read_csv(path), path.filename().string(), prompt_column, split_column);
}

std::vector<ShapeTalkRow> select_rows(const std::vector<fs::path>& files, const RowSelection& sel,
                                      const std::string& prompt_column) {
  std::vector<ShapeTalkRow> out;
  for (const auto& f : files) {
    io::CsvTable t = io::read_csv(f);
    if (!sel.split.empty()) (void)t.column(sel.split_column);  // InputError naming the file and column
    std::vector<ShapeTalkRow> rows = rows_of_table(t, f.filename().string(), prompt_column, sel.split_column);
    for (size_t r = 0; r < rows.size(); ++r) {
      if (!sel.split.empty() && rows[r].split != sel.split) continue;
      // changeit3d_net.py prepare_input_data: restrict_shape_class tests target_object_class.
      const std::string& cls = rows[r].target_class.empty() ? rows[r].source_class : rows[r].target_class;
      if (!sel.classes.empty() && std::find(sel.classes.begin(), sel.classes.end(), cls) == sel.classes.end())
        continue;
      out.push_back(std::move(rows[r]));
    }
  }
  return out;
}

CsvPart csv_part(const ShapeTalkRow& row) {
  const segment::Category* cat = nullptr;
  for (auto& c : segment::all_categories())
    if (c.name == to_lower(row.source_class)) cat = &c;
  if (!cat) return {};
  const std::pair<const char*, const std::string*> cols[] = {
      {"part_keywords", &row.part_keywords}, {"part_manually", &row.part_manually}, {"part_llama3", &row.part_llama3}};
  for (auto& [name, value] : cols) {
    std::string v = to_lower(trim(*value));
    if (v.empty() || v == "unknown" || v == "nan" || v == "none") continue;
    if (v.find_first_of(" \t") != std::string::npos) continue;  // a sentence, not a part name
    std::string p = segment::part_for_word(*cat, v);
    if (!p.empty()) return {p, name};
  }
  return {};
}

fs::path shape_path(const fs::path& shapetalk_dir, const std::string& source_uid) {
  if (source_uid.empty()) throw InputError("source_uid", "empty uid");
  fs::path a = shapetalk_dir / "point_clouds" / "scaled_to_align_rendering" / (source_uid + ".npz");
  if (fs::exists(a)) return a;
  fs::path b = shapetalk_dir / (source_uid + ".npz");
  if (fs::exists(b)) return b;
  throw InputError(a.string(), "point cloud not found (nor " + b.string() + ")");
}

Shard parse_shard(const std::string& text) {
  auto slash = text.find('/');
  auto bad = [&] { return InputError("--shard", "expected K/N with 0 <= K < N (e.g. 0/4), got '" + text + "'"); };
  if (slash == std::string::npos) throw bad();
  std::string k = text.substr(0, slash), n = text.substr(slash + 1);
  auto digits = [](const std::string& s) {
    return !s.empty() && s.size() < 9 && std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); });
  };
  if (!digits(k) || !digits(n)) throw bad();
  Shard s{std::stoi(k), std::stoi(n)};
  if (s.count < 1 || s.index >= s.count) throw bad();
  return s;
}

}  // namespace bpc::eval
