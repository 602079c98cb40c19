// The output rules of util/output_paths.h: regular files only, symlinks followed, inputs never replaced, one run
// per output directory at a time.
#include "hdrslam/util/output_paths.h"

#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "hdrslam/util/atomic_file.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::ErrorOf;
using testing::ReadText;
using testing::TempDir;
using testing::WriteText;

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

TEST(ResolveOutputFile, RegularOrMissingFilesAreTheirOwnTarget) {
  TempDir dir;
  EXPECT_EQ(ResolveOutputFile(dir / "new.txt"), dir / "new.txt");
  WriteText(dir / "old.txt", "x");
  EXPECT_EQ(ResolveOutputFile(dir / "old.txt"), dir / "old.txt");
}

TEST(ResolveOutputFile, SymlinksAreFollowedToTheirTarget) {
  TempDir dir;
  fs::create_directories(dir / "real");
  WriteText(dir / "real" / "crf.txt", "old");
  fs::create_symlink("real/crf.txt", dir / "link.crf");     // relative to the link's directory
  fs::create_symlink(dir / "link.crf", dir / "link2.crf");  // a chain, absolute
  fs::create_symlink("real/missing.txt", dir / "dangling");
  EXPECT_EQ(ResolveOutputFile(dir / "link.crf"), dir / "real" / "crf.txt");
  EXPECT_EQ(ResolveOutputFile(dir / "link2.crf"), dir / "real" / "crf.txt");
  EXPECT_EQ(ResolveOutputFile(dir / "dangling"), dir / "real" / "missing.txt");
}

TEST(ResolveOutputFile, ASymlinkLoopIsNamed) {
  TempDir dir;
  fs::create_symlink("b", dir / "a");
  fs::create_symlink("a", dir / "b");
  const std::string message = ErrorOf([&] { ResolveOutputFile(dir / "a"); });
  EXPECT_TRUE(Contains(message, (dir / "a").string()) && Contains(message, "symlink loop")) << message;
}

TEST(ResolveOutputFile, DirectoriesAndFifosAreRefusedByName) {
  TempDir dir;
  fs::create_directories(dir / "d");
  std::string message = ErrorOf([&] { ResolveOutputFile(dir / "d"); });
  EXPECT_TRUE(Contains(message, (dir / "d").string()) && Contains(message, "is a directory")) << message;
  ASSERT_EQ(::mkfifo((dir / "fifo").c_str(), 0644), 0);
  message = ErrorOf([&] { ResolveOutputFile(dir / "fifo"); });
  EXPECT_TRUE(Contains(message, (dir / "fifo").string()) && Contains(message, "is a FIFO")) << message;
}

TEST(AtomicFile, WritesASymlinksTargetAndKeepsTheLink) {
  TempDir dir;
  WriteText(dir / "target.txt", "old");
  fs::create_symlink("target.txt", dir / "link.txt");
  WriteTextFileAtomic(dir / "link.txt", "new");
  EXPECT_TRUE(fs::is_symlink(dir / "link.txt"));
  EXPECT_EQ(ReadText(dir / "target.txt"), "new");
  EXPECT_EQ(testing::ListFiles(dir.path()), (std::vector<std::string>{"link.txt", "target.txt"}));  // no temporary
}

// Copies of /dev/null and /dev/full (mknod needs root): writing over them must fail and leave the nodes as they were.
TEST(AtomicFile, DeviceNodesAreNeverReplaced) {
  if (::geteuid() != 0) GTEST_SKIP() << "mknod needs root: device-node outputs not tested";
  TempDir dir;
  ASSERT_EQ(::mknod((dir / "null").c_str(), S_IFCHR | 0666, makedev(1, 3)), 0);
  ASSERT_EQ(::mknod((dir / "full").c_str(), S_IFCHR | 0666, makedev(1, 7)), 0);
  fs::create_symlink("full", dir / "link");
  for (const char* name : {"null", "full", "link"}) {
    const std::string message = ErrorOf([&] { WriteTextFileAtomic(dir / name, "data"); });
    EXPECT_TRUE(Contains(message, (dir / name).string()) && Contains(message, "character device")) << message;
  }
  EXPECT_EQ(fs::status(dir / "null").type(), fs::file_type::character);
  EXPECT_EQ(fs::status(dir / "full").type(), fs::file_type::character);
  EXPECT_TRUE(fs::is_symlink(dir / "link"));
  AtomicOutputs outputs;
  EXPECT_TRUE(Contains(ErrorOf([&] { outputs.Add(dir / "null"); }), "character device"));
}

TEST(CheckNotAnInput, AnOutputThatIsOrContainsAnInputIsRefused) {
  TempDir dir;
  fs::create_directories(dir / "r2" / "sub" / "seq" / "rgb");
  WriteText(dir / "r2" / "sub" / "seq" / "rgb.txt", "");
  WriteText(dir / "list.txt", "");
  const std::vector<fs::path> inputs = {dir / "r2" / "sub" / "seq", dir / "list.txt"};
  // The input itself, as a file or a directory, and any directory above it.
  for (const fs::path& output : {dir / "list.txt", dir / "r2" / "sub" / "seq", dir / "r2" / "sub", dir.path()}) {
    const std::string message = ErrorOf([&] { CheckNotAnInput(output, inputs, OutputKind::kDirectory); });
    EXPECT_TRUE(Contains(message, output.string())) << message;
  }
  EXPECT_TRUE(Contains(ErrorOf([&] { CheckNotAnInput(dir / "list.txt", inputs, OutputKind::kFile); }), "input"));
  // Spelled differently: a trailing separator, "..", a symlink to the directory.
  fs::create_symlink(dir / "r2" / "sub", dir / "alias");
  for (const fs::path& output : {fs::path((dir / "r2" / "sub").string() + "/"), dir / "r2" / "sub" / "seq" / "rgb" / "..",
                                 dir / "alias", dir / "alias" / "seq"})
    EXPECT_TRUE(Contains(ErrorOf([&] { CheckNotAnInput(output, inputs, OutputKind::kDirectory); }), "input"))
        << output;
  // Inside an input directory, beside it, or a file named like a directory above one: allowed.
  EXPECT_NO_THROW(CheckNotAnInput(dir / "r2" / "sub" / "seq" / "vignetting.exr", inputs, OutputKind::kFile));
  EXPECT_NO_THROW(CheckNotAnInput(dir / "r2" / "sub" / "seq" / "out", inputs, OutputKind::kDirectory));
  EXPECT_NO_THROW(CheckNotAnInput(dir / "r2" / "sub" / "seq2", inputs, OutputKind::kDirectory));
  EXPECT_NO_THROW(CheckNotAnInput(dir / "r2", inputs, OutputKind::kFile));
}

TEST(AtomicOutputs, RefusesInputsAlwaysAndExistingFilesUnlessOverwriting) {
  TempDir dir;
  WriteText(dir / "list.txt", "input");
  WriteText(dir / "crf.txt", "old");
  fs::create_symlink("list.txt", dir / "alias.txt");
  for (const bool overwrite : {false, true}) {
    AtomicOutputs outputs(overwrite, {dir / "list.txt"});
    EXPECT_TRUE(Contains(ErrorOf([&] { outputs.Add(dir / "list.txt"); }), "input"));
    EXPECT_TRUE(Contains(ErrorOf([&] { outputs.Add(dir / "alias.txt"); }), "input"));
  }
  AtomicOutputs refusing(false, {});
  EXPECT_TRUE(Contains(ErrorOf([&] { refusing.Add(dir / "crf.txt"); }), "exists (use --overwrite"));
  AtomicOutputs overwriting(true, {});
  const fs::path temp = overwriting.Add(dir / "crf.txt");
  EXPECT_TRUE(Contains(ErrorOf([&] { overwriting.Add(dir / "crf.txt"); }), "named twice"));
  WriteText(temp, "new");
  overwriting.CommitAll();
  EXPECT_EQ(ReadText(dir / "crf.txt"), "new");
  EXPECT_EQ(ReadText(dir / "list.txt"), "input");
}

TEST(OutputLock, ASecondClaimOnATargetFailsAtOnceNamingTheHolder) {
  TempDir dir;
  {
    OutputLock lock(dir / "out");
    EXPECT_TRUE(fs::exists(dir / "out.lock"));
    const std::string message = ErrorOf([&] { OutputLock second(dir / "out/"); });
    EXPECT_TRUE(Contains(message, (dir / "out").string())) << message;
    EXPECT_TRUE(Contains(message, fmt::format("is being written by another run (pid {})", ::getpid()))) << message;
    OutputLock other(dir / "out2");  // another target in the same directory: not blocked
  }
  EXPECT_FALSE(fs::exists(dir / "out.lock"));  // released and removed
  EXPECT_FALSE(fs::exists(dir / "out2.lock"));
  OutputLock again(dir / "out");
}

TEST(OutputLock, AStaleLockFileIsTakenOver) {
  TempDir dir;
  WriteText(dir / "out.lock", "999999999\n");  // a killed run's file: no process holds its flock
  OutputLock lock(dir / "out");
  EXPECT_EQ(ReadText(dir / "out.lock"), fmt::format("{}\n", ::getpid()));
}

TEST(StagedDirectory, UniquePartialsStaleOnesRemovedCommitOrCleanUp) {
  TempDir dir;
  fs::create_directories(dir / "out.partial" / "x");      // the legacy name of a killed run
  fs::create_directories(dir / "out.partial-123-0" / "y");  // a killed run of this version
  fs::create_directories(dir / "out2.partial-123-0");     // another target's: not ours to remove
  fs::create_directories(dir / "out.partial-notes");      // not a partial directory's name
  fs::path first;
  {
    StagedDirectory staged(dir / "out/");
    first = staged.partial();
    EXPECT_EQ(staged.target(), dir / "out");
    EXPECT_TRUE(IsPartialDirectoryOf(first.filename().string(), "out")) << first;
    EXPECT_TRUE(fs::is_directory(first));
    EXPECT_FALSE(fs::exists(dir / "out.partial"));
    EXPECT_FALSE(fs::exists(dir / "out.partial-123-0"));
    EXPECT_TRUE(fs::exists(dir / "out2.partial-123-0"));
    EXPECT_TRUE(fs::exists(dir / "out.partial-notes"));
    EXPECT_TRUE(Contains(ErrorOf([&] { StagedDirectory second(dir / "out"); }), "being written by another run"));
    WriteText(first / "a.txt", "abandoned");
  }
  EXPECT_FALSE(fs::exists(first));  // not committed: removed
  EXPECT_FALSE(fs::exists(dir / "out"));
  {
    StagedDirectory staged(dir / "out");
    EXPECT_NE(staged.partial(), first);  // per run
    WriteText(staged.partial() / "b.txt", "kept");
    staged.Commit();
  }
  EXPECT_EQ(ReadText(dir / "out" / "b.txt"), "kept");
  EXPECT_FALSE(fs::exists(dir / "out.lock"));
}

TEST(StagedDirectory, ASymlinkedOutputDirectoryIsReplacedAtItsTarget) {
  TempDir dir;
  fs::create_directories(dir / "real");
  WriteText(dir / "real" / "old.txt", "old");
  fs::create_symlink("real", dir / "link");
  {
    StagedDirectory staged(dir / "link");
    EXPECT_EQ(staged.target(), dir / "real");
    WriteText(staged.partial() / "new.txt", "new");
    staged.Commit();
  }
  EXPECT_TRUE(fs::is_symlink(dir / "link"));
  EXPECT_EQ(testing::ListFiles(dir / "link"), std::vector<std::string>{"new.txt"});
  WriteText(dir / "file", "x");
  EXPECT_TRUE(Contains(ErrorOf([&] { StagedDirectory staged(dir / "file"); }), "not a directory"));
}

TEST(IsPartialDirectoryOf, NamesOnlyThePartialsOfThatTarget) {
  EXPECT_TRUE(IsPartialDirectoryOf("out.partial", "out"));
  EXPECT_TRUE(IsPartialDirectoryOf("out.partial-42-7", "out"));
  EXPECT_FALSE(IsPartialDirectoryOf("out.partial-42", "out"));
  EXPECT_FALSE(IsPartialDirectoryOf("out.partial-42-7x", "out"));
  EXPECT_FALSE(IsPartialDirectoryOf("out2.partial-42-7", "out"));
  EXPECT_FALSE(IsPartialDirectoryOf("out", "out"));
}

}  // namespace
}  // namespace hdrslam
