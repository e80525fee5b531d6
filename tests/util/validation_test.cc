#include "util/validation.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace fotune::util {
namespace {

TEST(Validation, ProblemsBecomeOneLine) {
  EXPECT_EQ(JoinProblems(""), "");
  EXPECT_EQ(JoinProblems("a: must be > 0\n"), "a: must be > 0");
  EXPECT_EQ(JoinProblems("a: x\nb: y\n\n"), "a: x; b: y");
  EXPECT_EQ(JoinProblems("a: x\nb: y"), "a: x; b: y");
  EXPECT_NO_THROW(ThrowIfProblems(""));
  try {
    ThrowIfProblems("h: 0 must be > 0\nT: -1 must be > 0\n", "solver");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "solver: h: 0 must be > 0; T: -1 must be > 0");
  }
  try {
    ThrowIfProblems("h: 0 must be > 0\n");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "h: 0 must be > 0");
  }
}

}  // namespace
}  // namespace fotune::util
