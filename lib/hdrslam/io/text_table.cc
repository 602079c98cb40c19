#include "hdrslam/io/text_table.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include <spdlog/spdlog.h>

#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {

TextTable ReadTextTable(const std::filesystem::path& path) {
  CheckInputFile(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowFileError(path, "cannot open for reading");
  std::stringstream buffer;
  buffer << in.rdbuf();
  return ParseTextTable(buffer.str(), path);
}

TextTable ParseTextTable(std::string text, const std::filesystem::path& name) {
  const std::filesystem::path& path = name;
  StripByteOrderMark(text);  // a UTF-8 BOM (Windows editors) is not part of the first field

  TextTable table;
  table.path = path;
  table.last_line_unterminated = !text.empty() && text.back() != '\n';
  std::istringstream lines(text);
  std::string line;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    std::istringstream fields(line);
    TextRow row{number, {}};
    for (std::string field; fields >> field;) row.fields.push_back(field);
    if (!row.fields.empty()) table.rows.push_back(std::move(row));
  }
  table.last_line = number;
  return table;
}

bool DropTornLastRow(TextTable& table, std::size_t expected_fields) {
  // Only the file's own unterminated last line can be torn; a short row before it is malformed, not torn.
  if (!table.last_line_unterminated || table.rows.empty() || table.rows.back().line != table.last_line) return false;
  if (table.rows.back().fields.size() >= expected_fields) return false;
  spdlog::warn("{}", FormatLocation(table.path, table.rows.back().line, "dropping torn last line"));
  table.rows.pop_back();
  return true;
}

void TextTable::Fail(const TextRow& row, const std::string& message) const { ThrowFileError(path, row.line, message); }

void TextTable::RequireFields(const TextRow& row, std::size_t count, const char* layout) const {
  if (row.fields.size() < count)
    Fail(row, fmt::format("expected '{}', found {} field(s)", layout, row.fields.size()));
}

double TextTable::Double(const TextRow& row, std::size_t index, const char* what) const {
  if (index >= row.fields.size()) Fail(row, fmt::format("missing {}", what));
  const std::string& s = row.fields[index];
  double value = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(value))
    Fail(row, fmt::format("expected a finite number for {}, found '{}'", what, Excerpt(s)));
  return value;
}

int TextTable::Int(const TextRow& row, std::size_t index, const char* what) const {
  if (index >= row.fields.size()) Fail(row, fmt::format("missing {}", what));
  const std::string& s = row.fields[index];
  int value = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
  if (ec != std::errc() || end != s.data() + s.size())
    Fail(row, fmt::format("expected an integer for {}, found '{}'", what, Excerpt(s)));
  return value;
}

std::string FormatTextTable(const std::vector<std::string>& header,
                            const std::vector<std::vector<std::string>>& rows) {
  std::vector<std::size_t> width(header.size(), 0);
  for (std::size_t c = 0; c < header.size(); ++c) width[c] = header[c].size();
  for (const auto& row : rows)
    for (std::size_t c = 0; c < row.size() && c < width.size(); ++c) width[c] = std::max(width[c], row[c].size());
  auto line = [&](const std::vector<std::string>& cells) {
    std::string out;
    for (std::size_t c = 0; c < width.size(); ++c) {
      const std::string cell = c < cells.size() ? cells[c] : "";
      const std::string pad(width[c] - std::min(width[c], cell.size()), ' ');
      if (c > 0) out += "  ";
      out += c == 0 ? cell + pad : pad + cell;
    }
    while (!out.empty() && out.back() == ' ') out.pop_back();
    return out + "\n";
  };
  std::string out = line(header);
  std::size_t total = 0;
  for (std::size_t c = 0; c < width.size(); ++c) total += width[c] + (c > 0 ? 2 : 0);
  out += std::string(total, '-') + "\n";
  for (const auto& row : rows) out += line(row);
  return out;
}

}  // namespace hdrslam
