// Inputs are opened by path only once they are what the reader expects: a FIFO given as rgb.txt would block the
// reader forever, and a directory or a symlink loop read as a file would be reported as "not found".
// And the one way a message quotes what it read from a file (Excerpt).
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace hdrslam {

// What is at `path`, for messages: "a regular file", "a directory", "a FIFO", "a socket", "a block device",
// "a character device", "a symbolic link loop", "a dangling symbolic link", or "" when nothing is there.
// Symlinks are followed.
std::string DescribeFileType(const std::filesystem::path& path);

// Throws hdrslam::Error "PATH: WHAT not found" when nothing is there, "PATH: is a FIFO, not a regular file" (and
// so on) when it is something else. `what` names the input in the first message ("file", "image file").
void CheckInputFile(const std::filesystem::path& path, const std::string& what = "file");
// The same for a directory input ("PATH: is a regular file, not a directory").
void CheckInputDirectory(const std::filesystem::path& path, const std::string& what = "directory");
// A list file or a directory (the exposure-stack readers accept either).
void CheckInputFileOrDirectory(const std::filesystem::path& path);

// `text` (a token read from a file) as a message may quote it: bytes that are not printable ASCII written \xNN,
// and cut after `max_chars` characters with "... (N bytes)", so that neither a binary header nor a 10 MB token
// reaches the terminal.
std::string Excerpt(std::string_view text, std::size_t max_chars = 80);

// Skips a UTF-8 byte order mark (EF BB BF) at the start of `line` (the first line of a text file).
void StripByteOrderMark(std::string& line);

}  // namespace hdrslam
