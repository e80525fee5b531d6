#include "util/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace fotune::util {
namespace {

namespace fs = std::filesystem;

std::string Read(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() / ("fotune_atomic_test_" + std::to_string(getpid()) + "_" +
                                     testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "victim") << "theirs";
  }
  void TearDown() override { fs::remove_all(dir_); }
  int Entries() const {
    int n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++n;
    return n;
  }
  fs::path dir_;
};

TEST_F(AtomicFileTest, WritesTheContentWithMode0644AndLeavesNoTemporary) {
  WriteFileAtomically(dir_ / "sub/out.txt", "abc\n");
  EXPECT_EQ(Read(dir_ / "sub/out.txt"), "abc\n");
  struct stat info {};
  ASSERT_EQ(::stat((dir_ / "sub/out.txt").c_str(), &info), 0);
  EXPECT_EQ(info.st_mode & 0777, 0644u);
  WriteFileAtomically(dir_ / "sub/out.txt", "");
  EXPECT_EQ(Read(dir_ / "sub/out.txt"), "");
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_ / "sub")) ++files;
  EXPECT_EQ(files, 1);
}

TEST_F(AtomicFileTest, ALinkAtTheOldTemporaryNameOrAtThePathIsNeverWrittenThrough) {
  fs::create_symlink(dir_ / "victim", dir_ / "out.txt.partial");
  fs::create_symlink(dir_ / "victim", dir_ / "out.txt");
  WriteFileAtomically(dir_ / "out.txt", "mine");
  EXPECT_EQ(Read(dir_ / "victim"), "theirs");
  EXPECT_FALSE(fs::is_symlink(dir_ / "out.txt"));
  EXPECT_EQ(Read(dir_ / "out.txt"), "mine");
  EXPECT_TRUE(fs::is_symlink(dir_ / "out.txt.partial"));  // not ours: left alone
}

TEST_F(AtomicFileTest, ADirectoryInTheWayIsAFileErrorNamingThePathAndLeavesNoTemporary) {
  fs::create_directories(dir_ / "out.txt/inner");
  const int before = Entries();
  try {
    WriteFileAtomically(dir_ / "out.txt", "x");
    FAIL() << "no error";
  } catch (const FileError& e) {
    EXPECT_NE(std::string(e.what()).find("out.txt': it is a directory"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(Entries(), before);
}

TEST_F(AtomicFileTest, UniqueDirectoriesAreNewAndPrivate) {
  const fs::path a = MakeUniqueDirectory(dir_, "x-"), b = MakeUniqueDirectory(dir_, "x-");
  EXPECT_NE(a, b);
  EXPECT_TRUE(fs::is_directory(a));
  struct stat info {};
  ASSERT_EQ(::stat(a.c_str(), &info), 0);
  EXPECT_EQ(info.st_mode & 0777, 0700u);
  EXPECT_THROW(MakeUniqueDirectory(dir_ / "victim", "y-"), FileError);
}

}  // namespace
}  // namespace fotune::util
