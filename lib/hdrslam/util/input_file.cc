#include "hdrslam/util/input_file.h"

#include <spdlog/fmt/fmt.h>

#include "hdrslam/util/error.h"

namespace hdrslam {
namespace fs = std::filesystem;

std::string DescribeFileType(const fs::path& path) {
  std::error_code ec;
  const fs::file_status target = fs::status(path, ec);
  if (ec && ec.value() == ELOOP) return "a symbolic link loop";
  if (target.type() == fs::file_type::not_found || target.type() == fs::file_type::none) {
    std::error_code link_ec;
    return fs::is_symlink(fs::symlink_status(path, link_ec)) ? "a dangling symbolic link" : "";
  }
  switch (target.type()) {
    case fs::file_type::regular: return "a regular file";
    case fs::file_type::directory: return "a directory";
    case fs::file_type::fifo: return "a FIFO";
    case fs::file_type::socket: return "a socket";
    case fs::file_type::block: return "a block device";
    case fs::file_type::character: return "a character device";
    default: return ec ? "unreadable (" + ec.message() + ")" : "not a regular file";
  }
}

namespace {

void CheckInput(const fs::path& path, const std::string& what, bool file_ok, bool directory_ok) {
  const std::string type = DescribeFileType(path);
  if (type.empty()) ThrowFileError(path, what + " not found");
  if ((file_ok && type == "a regular file") || (directory_ok && type == "a directory")) return;
  const char* expected = file_ok && directory_ok ? "a regular file or a directory"
                         : directory_ok          ? "a directory"
                                                 : "a regular file";
  ThrowFileError(path, fmt::format("is {}, not {}", type, expected));
}

}  // namespace

void CheckInputFile(const fs::path& path, const std::string& what) { CheckInput(path, what, true, false); }
void CheckInputDirectory(const fs::path& path, const std::string& what) { CheckInput(path, what, false, true); }
void CheckInputFileOrDirectory(const fs::path& path) { CheckInput(path, "file or directory", true, true); }

std::string Excerpt(std::string_view text, std::size_t max_chars) {
  std::string shown;
  std::size_t i = 0;
  for (; i < text.size() && shown.size() < max_chars; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7f) shown += static_cast<char>(c);
    else shown += fmt::format("\\x{:02X}", c);
  }
  if (i < text.size()) shown += fmt::format("... ({} bytes)", text.size());
  return shown;
}

void StripByteOrderMark(std::string& line) {
  if (line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);
}

}  // namespace hdrslam
