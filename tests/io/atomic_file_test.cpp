// AtomicFile's targets (regular, absent, symbolic links, and the non-regular files it refuses),
// its temporary names, the removal of stale and interrupted temporaries, and the read side's
// refusal of non-regular inputs.
#include "host/io/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <string>

#include "tests/test_support.h"

namespace {

namespace fs = std::filesystem;
using prt::test::expect_input_error;
using prt::test::read_bytes;
using prt::test::write_bytes;

class AtomicFileTest : public prt::test::TempDirTest {
 protected:
  AtomicFileTest() : TempDirTest("atomic_file_test") {}
  void write(const std::string& p, const std::string& bytes) {
    prt::write_file_atomically(p, bytes.data(), bytes.size());
  }
};

TEST_F(AtomicFileTest, FifosAndDirectoriesAreRefusedAndKept) {
  ASSERT_EQ(::mkfifo(path("pipe").c_str(), 0600), 0);
  expect_input_error([&] { write(path("pipe"), "x"); }, path("pipe"),
                     "is a FIFO, not a regular file: refusing to replace it");
  EXPECT_TRUE(fs::is_fifo(path("pipe")));
  fs::create_directories(path("dir"));
  expect_input_error([&] { write(path("dir"), "x"); }, path("dir"), "is a directory");
  EXPECT_TRUE(fs::is_directory(path("dir")));
  EXPECT_EQ(files(), (std::vector<std::string>{"dir", "pipe"}));  // no temporary left
}

TEST_F(AtomicFileTest, ADeviceIsRefusedNotReplaced) {
  // /dev/null is a character device every test machine has; as root a replacement would succeed.
  expect_input_error([&] { write("/dev/null", "x"); }, "/dev/null",
                     "is a character device, not a regular file");
  struct stat st {};
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
}

TEST_F(AtomicFileTest, ASymbolicLinkIsFollowedAndKept) {
  write_bytes(path("real.bin"), "old");
  fs::create_symlink("real.bin", path("link.bin"));  // relative to its directory
  write(path("link.bin"), "new");
  EXPECT_TRUE(fs::is_symlink(path("link.bin")));
  EXPECT_EQ(read_bytes(path("real.bin")), "new");
  // A dangling link names the file to create.
  fs::create_symlink("made.bin", path("dangling.bin"));
  write(path("dangling.bin"), "made");
  EXPECT_TRUE(fs::is_symlink(path("dangling.bin")));
  EXPECT_EQ(read_bytes(path("made.bin")), "made");
  // A link to a FIFO is refused like the FIFO.
  ASSERT_EQ(::mkfifo(path("pipe").c_str(), 0600), 0);
  fs::create_symlink("pipe", path("to_pipe"));
  expect_input_error([&] { write(path("to_pipe"), "x"); }, path("to_pipe"), "is a FIFO");
  EXPECT_EQ(files(), (std::vector<std::string>{"dangling.bin", "link.bin", "made.bin", "pipe",
                                               "real.bin", "to_pipe"}));
}

TEST_F(AtomicFileTest, ALongValidNameGetsAShortTemporary) {
  const std::string name(250, 'n');  // valid (<= 255 bytes), too long for the plain temporary
  write(path(name), "long");
  EXPECT_EQ(read_bytes(path(name)), "long");
  const std::string t = prt::temporary_name(name, 4194304, 18446744073709551615ul);
  EXPECT_LE(t.size(), 255u);
  EXPECT_EQ(t.rfind("." + name.substr(0, 64) + "~", 0), 0u) << t;
  EXPECT_NE(prt::temporary_name(name + "x", 1, 1), prt::temporary_name(name + "y", 1, 1));
  EXPECT_EQ(prt::temporary_name("a.prtb", 12, 3), ".a.prtb.tmp.12.3");
}

TEST_F(AtomicFileTest, StaleTemporariesOfDeadProcessesAreRemoved) {
  // A child that exits at once leaves a pid that no longer exists.
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ASSERT_GT(child, 0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  const std::string dead = prt::temporary_name("out.prtb", child, 7);
  const std::string alive = prt::temporary_name("out.prtb", 1, 7);  // pid 1 always exists
  const std::string other = prt::temporary_name("other.prtb", child, 7);
  write_bytes(path(dead), "stale");
  write_bytes(path(alive), "in use");
  write_bytes(path(other), "another target's");
  write(path("out.prtb"), "new");
  EXPECT_EQ(files(), (std::vector<std::string>{other, alive, "out.prtb"}));
}

// write_at places bytes at their offsets in any order, past the append position too, and
// leaves write()'s append position where it was.
TEST_F(AtomicFileTest, WriteAtPlacesBytesAtTheirOffsets) {
  {
    prt::AtomicFile f(path("at.bin"));
    f.write("head", 4);
    f.write_at("tail", 4, 10);
    f.write_at("mid", 3, 6);
    f.write_at("--", 2, 4);
    f.write("##", 2);  // appended after "head", over the "--"
    f.write_at("x", 1, 9);
    f.commit();
  }
  EXPECT_EQ(read_bytes(path("at.bin")), "head##midxtail");
  EXPECT_EQ(files(), std::vector<std::string>{"at.bin"});
}

TEST_F(AtomicFileTest, ASignalDuringAWriteRemovesTheTemporary) {
  write_bytes(path("out.bin"), "old");
  const pid_t child = ::fork();
  if (child == 0) {
    prt::AtomicFile f(path("out.bin"));
    f.write("partial", 7);
    ::raise(SIGTERM);
    ::_exit(0);  // not reached: the default action ends the process
  }
  ASSERT_GT(child, 0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(WTERMSIG(status), SIGTERM);
  EXPECT_EQ(files(), std::vector<std::string>{"out.bin"});
  EXPECT_EQ(read_bytes(path("out.bin")), "old");
}

TEST_F(AtomicFileTest, ReadersRefuseFifosAndDevicesWithoutBlocking) {
  ASSERT_EQ(::mkfifo(path("pipe").c_str(), 0600), 0);
  expect_input_error([&] { prt::ReadOnlyFd fd(path("pipe")); }, path("pipe"),
                     "is a FIFO, not a regular file");
  expect_input_error([&] { prt::ReadOnlyFd fd("/dev/zero"); }, "/dev/zero",
                     "is a character device, not a regular file");
  expect_input_error([&] { prt::require_regular_input(path("pipe")); }, path("pipe"), "is a FIFO");
  write_bytes(path("plain"), "x");
  prt::require_regular_input(path("plain"));
  prt::require_regular_input(path("absent"));  // the opener reports a missing file
  prt::ReadOnlyFd fd(path("plain"));
  char c = 0;
  EXPECT_EQ(fd.read_at(&c, 1, 0), 1u);
  EXPECT_EQ(c, 'x');
}

}  // namespace
