#include "hdrslam/io/yaml_file.h"

#include <spdlog/fmt/fmt.h>
#include <yaml-cpp/depthguard.h>  // YAML::DeepRecursion

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <string_view>

#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {
namespace fs = std::filesystem;
namespace {

bool IsDigit(char c) { return c >= '0' && c <= '9'; }

// The decimal exponent of the first non-zero digit of `mantissa` (digits [. digits]), 0 when all are zero.
long LeadingExponent(std::string_view mantissa) {
  const std::size_t point = std::min(mantissa.find('.'), mantissa.size());
  for (std::size_t k = 0; k < mantissa.size(); ++k) {
    if (mantissa[k] == '.' || mantissa[k] == '0') continue;
    return k < point ? static_cast<long>(point - k - 1) : -static_cast<long>(k - point);
  }
  return 0;
}

// A decimal number as OpenCV writes and reads them: [+-] digits [. digits] [(e|E) [+-] digits] with at least one
// mantissa digit ("5000." and ".5" are numbers), or .inf / .nan in YAML's or OpenCV's spelling. std::from_chars,
// not strtod: the decimal point is '.' whatever the process's locale.
std::optional<double> ParseDecimal(const std::string& s, bool* is_integer) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  *is_integer = false;
  const bool negative = !s.empty() && s[0] == '-';
  const std::string_view body = std::string_view(s).substr(!s.empty() && (s[0] == '+' || s[0] == '-') ? 1 : 0);
  if (body == ".inf" || body == ".Inf" || body == ".INF") return negative ? -kInf : kInf;
  if (body == ".nan" || body == ".NaN" || body == ".NAN" || body == ".Nan")
    return std::numeric_limits<double>::quiet_NaN();

  std::size_t i = 0;
  auto skip_digits = [&] {
    const std::size_t from = i;
    while (i < body.size() && IsDigit(body[i])) ++i;
    return i - from;
  };
  std::size_t mantissa_digits = skip_digits();
  const bool has_point = i < body.size() && body[i] == '.';
  if (has_point) ++i, mantissa_digits += skip_digits();
  if (mantissa_digits == 0) return std::nullopt;
  const std::size_t mantissa_end = i;
  long exponent = 0;
  const bool has_exponent = i < body.size() && (body[i] == 'e' || body[i] == 'E');
  if (has_exponent) {
    ++i;
    const bool exponent_negative = i < body.size() && body[i] == '-';
    if (i < body.size() && (body[i] == '+' || body[i] == '-')) ++i;
    const std::size_t from = i;
    if (skip_digits() == 0) return std::nullopt;
    for (std::size_t d = from; d < i; ++d) exponent = std::min(exponent * 10 + (body[d] - '0'), 1000000L);  // saturated
    if (exponent_negative) exponent = -exponent;
  }
  if (i != body.size()) return std::nullopt;

  double value = 0.0;
  const char* first = s.data() + (s[0] == '+' ? 1 : 0);
  const auto [end, ec] = std::from_chars(first, s.data() + s.size(), value);
  if (ec == std::errc::result_out_of_range) {  // from_chars leaves the value: overflow is inf, underflow 0
    value = LeadingExponent(body.substr(0, mantissa_end)) + exponent > 0 ? kInf : 0.0;
    if (negative) value = -value;
  } else if (ec != std::errc() || end != s.data() + s.size()) {
    return std::nullopt;
  }
  *is_integer = !has_point && !has_exponent;
  return value;
}

// A scalar's tag says how it was written: "?" plain, "!" quoted, or an explicit tag.
bool MayBeNumber(const YAML::Node& node) {
  const std::string& tag = node.Tag();
  return tag == "?" || tag == "tag:yaml.org,2002:int" || tag == "tag:yaml.org,2002:float";
}

int MarkLine(const YAML::Mark& mark) { return mark.is_null() || mark.line < 0 ? 0 : mark.line + 1; }

}  // namespace

// ------------------------------------------------------------------------------------------------ YamlFile

YamlFile::YamlFile(const fs::path& path) : path_(path) {
  CheckInputFile(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowFileError(path, "cannot open for reading");
  std::stringstream buffer;
  buffer << in.rdbuf();
  text_ = buffer.str();
  // yaml-cpp would decode UTF-16 and UTF-32 (told by a byte order mark or NUL bytes), and its marks would then
  // not index the text; these files are UTF-8. A UTF-8 byte order mark is dropped (the line numbers stay).
  if (text_.rfind("\xEF\xBB\xBF", 0) == 0) text_.erase(0, 3);
  if (text_.rfind("\xFE\xFF", 0) == 0 || text_.rfind("\xFF\xFE", 0) == 0)
    Fail(1, "is UTF-16 (YAML files here are UTF-8 text)");
  if (const std::size_t nul = text_.find('\0'); nul != std::string::npos)
    Fail(1 + static_cast<int>(std::count(text_.begin(), text_.begin() + static_cast<long>(nul), '\n')),
         "contains a NUL byte (YAML files here are UTF-8 text)");
  // OpenCV's first line, %YAML:1.0, is a directive named "YAML:1.0" to YAML, which ignores directives it does
  // not know (YAML 1.2, 6.8): files with and without it parse alike.
  try {
    root_ = YAML::Load(text_);
  } catch (const YAML::DeepRecursion& e) {
    Fail(MarkLine(e.mark), fmt::format("not valid YAML: nested too deeply ({} levels)", e.depth()));
  } catch (const YAML::Exception& e) {
    Fail(MarkLine(e.mark), "not valid YAML: " + e.msg);
  } catch (const std::exception& e) {
    Fail(0, std::string("not valid YAML: ") + e.what());
  }
  if (!root_.IsMap()) ThrowFileError(path, "the YAML document must be a map of keys");
}

bool YamlFile::IsAbsent(const YAML::Node& node) const { return !node.IsDefined() || (node.IsNull() && !Text(node)); }

std::optional<std::string> YamlFile::Text(const YAML::Node& node) const {
  if (!node.IsDefined()) return std::nullopt;
  if (node.IsScalar()) return node.Scalar();
  if (!node.IsNull()) return std::nullopt;
  // A null: the plain word at its mark, if it is one of YAML's null words (an empty value has no word there).
  const int pos = node.Mark().pos;
  if (pos < 0 || static_cast<std::size_t>(pos) >= text_.size()) return std::nullopt;
  for (const char* word : {"null", "Null", "NULL", "~"}) {
    const std::size_t length = std::strlen(word);
    if (text_.compare(static_cast<std::size_t>(pos), length, word) != 0) continue;
    const std::size_t after = static_cast<std::size_t>(pos) + length;
    if (after == text_.size() || std::strchr(" \t\r\n,]}#", text_[after]) != nullptr) return std::string(word);
  }
  return std::nullopt;
}

std::optional<double> YamlFile::Number(const YAML::Node& node) const {
  if (!node.IsDefined() || !node.IsScalar() || !MayBeNumber(node)) return std::nullopt;
  bool is_integer = false;
  return ParseDecimal(node.Scalar(), &is_integer);
}

bool YamlFile::IsInteger(const YAML::Node& node) const {
  if (!node.IsDefined() || !node.IsScalar() || !MayBeNumber(node)) return false;
  bool is_integer = false;
  return ParseDecimal(node.Scalar(), &is_integer).has_value() && is_integer;
}

int YamlFile::Line(const YAML::Node& node) { return node.IsDefined() ? MarkLine(node.Mark()) : 0; }

void YamlFile::Fail(int line, const std::string& message) const { ThrowFileError(path_, line, message); }

// ------------------------------------------------------------------------------------------------ YamlMap

YamlMap::YamlMap(const YamlFile& file, const YAML::Node& node, std::string where,
                 std::initializer_list<const char*> allowed)
    : file_(file), node_(node), where_(std::move(where)) {
  if (!node.IsDefined() || !node.IsMap())
    file_.Fail(where_.empty() ? 0 : YamlFile::Line(node),
               fmt::format("{} must be a map", where_.empty() ? "the document" : where_));
  std::set<std::string> names;
  std::string list;
  for (const char* key : allowed) {
    names.insert(key);
    list += list.empty() ? key : fmt::format(", {}", key);
  }
  for (const auto& pair : node) {
    const std::optional<std::string> key = file_.Text(pair.first);
    if (!key || key->empty()) file_.Fail(YamlFile::Line(pair.first), Prefix() + "keys must be non-empty strings");
    if (!names.empty() && !names.count(*key))
      file_.Fail(YamlFile::Line(pair.first),
                 fmt::format("{}unknown key '{}' (expected one of: {})", Prefix(), Excerpt(*key), list));
    // yaml-cpp keeps both of a repeated key; FileStorage took one of them. Either way one value is lost: an error.
    if (!entries_.emplace(*key, Entry{pair.first, pair.second}).second)
      file_.Fail(YamlFile::Line(pair.first), fmt::format("{}key '{}' is repeated", Prefix(), Excerpt(*key)));
  }
}

void YamlMap::Fail(const std::string& message) const {
  file_.Fail(where_.empty() ? 0 : YamlFile::Line(node_), message);
}

void YamlMap::FailKey(const char* key, const std::string& message) const {
  const Entry* entry = Find(key);
  int line = 0;
  if (entry) line = YamlFile::Line(file_.IsAbsent(entry->value) ? entry->key : entry->value);
  else if (!where_.empty()) line = YamlFile::Line(node_);
  file_.Fail(line, fmt::format("{}key '{}' {}", Prefix(), key, message));
}

const YamlMap::Entry* YamlMap::Find(const char* key) const {
  const auto it = entries_.find(key);
  return it == entries_.end() ? nullptr : &it->second;
}

bool YamlMap::Has(const char* key) const {
  const Entry* entry = Find(key);
  return entry && !file_.IsAbsent(entry->value);
}

YAML::Node YamlMap::Node(const char* key) const {
  if (!Has(key)) FailKey(key, "is missing");
  return Find(key)->value;
}

double YamlMap::Number(const char* key) const {
  const std::optional<double> value = file_.Number(Node(key));
  if (!value) FailKey(key, "must be a number");
  if (!std::isfinite(*value)) FailKey(key, "must be finite");
  return *value;
}

int YamlMap::Int(const char* key) const {
  const YAML::Node node = Node(key);
  const std::optional<double> value = file_.Number(node);
  if (!value || !file_.IsInteger(node)) FailKey(key, "must be an integer");
  if (*value < std::numeric_limits<int>::min() || *value > std::numeric_limits<int>::max())
    FailKey(key, fmt::format("must be an integer in [{}, {}]", std::numeric_limits<int>::min(),
                             std::numeric_limits<int>::max()));
  return static_cast<int>(*value);
}

std::string YamlMap::String(const char* key) const {
  const std::optional<std::string> text = file_.Text(Node(key));
  if (!text) FailKey(key, "must be a string");
  return *text;
}

bool YamlMap::Bool(const char* key, bool fallback) const {
  if (!Has(key)) return fallback;
  const std::optional<std::string> text = file_.Text(Node(key));
  if (text == "1" || text == "true") return true;
  if (text == "0" || text == "false") return false;
  FailKey(key, "must be 0, 1, true or false");
}

std::vector<double> YamlMap::Numbers(const char* key, int count) const {
  const YAML::Node node = Node(key);
  const std::string expected = fmt::format("must be a list of {} numbers", count);
  if (!node.IsSequence() || static_cast<int>(node.size()) != count) FailKey(key, expected);
  std::vector<double> values;
  for (const YAML::Node& item : node) {
    const std::optional<double> value = file_.Number(item);
    if (!value) FailKey(key, expected);
    if (!std::isfinite(*value)) FailKey(key, "must be finite");
    values.push_back(*value);
  }
  return values;
}

std::vector<YAML::Node> YamlMap::Sequence(const char* key) const {
  std::vector<YAML::Node> items;
  if (!Has(key)) return items;
  const YAML::Node node = Node(key);
  if (!node.IsSequence()) FailKey(key, "must be a list");
  for (const YAML::Node& item : node) items.push_back(item);
  return items;
}

std::string YamlMap::PeekString(const YamlFile& file, const YAML::Node& node, const char* key) {
  if (!node.IsDefined() || !node.IsMap()) return "";
  for (const auto& pair : node)
    if (file.Text(pair.first) == key) return file.Text(pair.second).value_or("");
  return "";
}

// ------------------------------------------------------------------------------------------------ writing

void WriteYamlString(cv::FileStorage& out, const char* key, const std::string& value) {
  // Escapes of YAML 1.2's double-quoted style that OpenCV's reader knows too: \" \\ \n \r \t (other control
  // characters as \xNN, which only YAML reads). FileStorage writes a string that begins and ends with '"' as it is.
  std::string quoted = "\"";
  for (const char c : value) {
    const auto byte = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') quoted += {'\\', c};
    else if (c == '\n') quoted += "\\n";
    else if (c == '\r') quoted += "\\r";
    else if (c == '\t') quoted += "\\t";
    else if (byte < 0x20 || byte == 0x7f) quoted += fmt::format("\\x{:02x}", byte);
    else quoted += c;
  }
  quoted += '"';
  cv::write(out, key, quoted);
}

}  // namespace hdrslam
