#pragma once
// ShapeTalk / l-ShapeTalk CSV rows for batch evaluation (changeit3d
// scripts/evaluate_change_it_3d.py; BlendedPC datasets/ for l-ShapeTalk).
//
//  * Columns are read by header name (segment/csv.hpp), because the real files
//    order their last columns differently; the columns eval needs are
//    source_uid, source_object_class, the split column (changeit_split) and the
//    prompt column (utterance_spelled by default); utterance, utterance_llama3,
//    part_keywords, part_manually and part_llama3 are read when present.
//  * Selection (ChangeIt3D evaluate_change_it_3d.py): rows whose split column
//    equals the split (default "test") and whose target_object_class (as
//    changeit3d_net.py prepare_input_data tests it; source_object_class in a file
//    without that column) is one of the classes (default chair, table, lamp), in
//    file order, the files in the order given. The selection index of a row is its position in that list.
//  * Prompt: `utterance_spelled` by default, the text BlendedPC's training code
//    feeds the model (shapetalk.py@bb0d7d2, its text field), which is
//    also what ChangeIt3D evaluates with (evaluate_change_it_3d.py).
//  * Part (l-ShapeTalk): the first of part_keywords, part_manually, part_llama3
//    whose value is a part of the row's class (a part name or a one-word
//    synonym of one, segment::part_for_word), skipping unknown / nan / empty,
//    as shapetalk.py@bb0d7d2 does; multi-word cells (v0's part_llama3 holds
//    sentences) are not part names and are skipped. A row with such a part is
//    an l-ShapeTalk row; the others take the part from the prompt.
//  * Shape: source_uid (= class/dataset/model_name) names
//    <shapetalk>/point_clouds/scaled_to_align_rendering/<uid>.npz (ShapeTalk's
//    layout); a flat <shapetalk>/<uid>.npz (the layout of
//    ../shared/fixtures/shapetalk/ and BlendedPC's demo folder) is accepted too.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace bpc::eval {

struct ShapeTalkRow {
  std::string csv;           // file name the row came from (no directory)
  int64_t csv_row = 0;       // 0-based data row in that file (the header is not a row)
  std::string source_uid;    // class/dataset/model_name
  std::string source_class;  // source_object_class
  std::string target_class;  // target_object_class ("" when absent)
  std::string split;         // value of the split column
  std::string utterance;          // "" when the column is absent
  std::string utterance_spelled;  // "" when absent
  std::string utterance_llama3;   // "" when absent
  std::string prompt;        // the prompt column's value
  std::string part_keywords, part_manually, part_llama3;  // "" when absent
  std::string row_id;        // stable_row_id(...)
};

// Reads every data row of a ShapeTalk-preprocessed or l-ShapeTalk CSV.
// InputError naming the file when a required column (source_uid,
// source_object_class, the prompt column) is absent; `split` is "" when the
// split column is.
std::vector<ShapeTalkRow> read_shapetalk_csv(const std::filesystem::path& path,
                                             const std::string& prompt_column = "utterance_spelled",
                                             const std::string& split_column = "changeit_split");

struct RowSelection {
  std::string split = "test";
  std::string split_column = "changeit_split";
  std::vector<std::string> classes = {"chair", "table", "lamp"};  // empty = every class
};

// The rows of `files` (in order) that pass the selection, in file order.
// InputError when a file lacks the split column.
std::vector<ShapeTalkRow> select_rows(const std::vector<std::filesystem::path>& files, const RowSelection& sel,
                                      const std::string& prompt_column = "utterance_spelled");

// "<csv stem>.<csv_row>.<uid with '/' as '_'>.<first 8 hex of sha256(utterance)>":
// stable across runs, shards and machines, and safe as a folder name.
std::string stable_row_id(const std::string& csv_name, int64_t csv_row, const std::string& source_uid,
                          const std::string& utterance);

// The CSV's part for the row (rule above), and which column gave it; both ""
// when the CSV gives none.
struct CsvPart {
  std::string part;
  std::string column;
};
CsvPart csv_part(const ShapeTalkRow& row);

// The point cloud of a uid (layouts above). InputError naming both paths tried
// when neither exists.
std::filesystem::path shape_path(const std::filesystem::path& shapetalk_dir, const std::string& source_uid);

// "K/N" -> {K, N}, 0 <= K < N. InputError otherwise.
struct Shard {
  int index = 0;
  int count = 1;
  std::string str() const { return std::to_string(index) + "/" + std::to_string(count); }
};
Shard parse_shard(const std::string& text);

// The deterministic partition: after the selection and --limit, the row at
// selection index i belongs to shard i mod N.
inline bool in_shard(int64_t selection_index, const Shard& s) { return selection_index % s.count == s.index; }

}  // namespace bpc::eval
