// Whitespace-separated text files with '#' comments: the common ground of every list, index and
// trajectory format in docs/formats.md. Parse errors name the file and line. And the other direction: aligned
// tables for people (the tools' summaries on stdout).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace hdrslam {

struct TextRow {
  int line = 0;  // 1-based line number in the file
  std::vector<std::string> fields;
};

struct TextTable {
  std::filesystem::path path;
  std::vector<TextRow> rows;      // non-empty, non-comment lines
  bool last_line_unterminated = false;  // the file did not end with a newline (a torn write?)
  int last_line = 0;                    // number of the file's last line

  // Field `index` of `row` as a finite double / int; throws "FILE:LINE: expected <what> ..." otherwise.
  double Double(const TextRow& row, std::size_t index, const char* what) const;
  int Int(const TextRow& row, std::size_t index, const char* what) const;
  // Throws unless the row has at least `count` fields.
  void RequireFields(const TextRow& row, std::size_t count, const char* layout) const;
  [[noreturn]] void Fail(const TextRow& row, const std::string& message) const;
};

// Reads `path`; throws hdrslam::Error naming the file when it is missing or unreadable.
TextTable ReadTextTable(const std::filesystem::path& path);
// The same from text already read (a list on stdin); `name` stands for the file in messages ("<stdin>").
TextTable ParseTextTable(std::string text, const std::filesystem::path& name);

// Drops the last row with a warning if the file was torn (unterminated last line with fewer than
// `expected_fields` fields). Returns true if a row was dropped.
bool DropTornLastRow(TextTable& table, std::size_t expected_fields);

// Columns padded to their widest cell (the first left-aligned, the others right-aligned), a rule under the
// header, one line per row; rows shorter than the header are padded with empty cells. Ends with a newline.
std::string FormatTextTable(const std::vector<std::string>& header,
                            const std::vector<std::vector<std::string>>& rows);

}  // namespace hdrslam
