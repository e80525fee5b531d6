#include "util/validation.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace fotune::util {
namespace {

TEST(Validation, ProblemsFormatAsPathColonMessage) {
  Problems p;
  EXPECT_TRUE(p.empty());
  EXPECT_EQ(p.Lines(), "");
  EXPECT_EQ(p.OneLine(), "");
  p.Add("h", "0 must be > 0");
  p.Add("", "the object is empty");
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p.list()[0].path, "h");
  EXPECT_EQ(p.list()[0].message, "0 must be > 0");
  EXPECT_EQ(FormatProblem(p.list()[1]), "the object is empty");
  EXPECT_EQ(p.Lines(), "h: 0 must be > 0\nthe object is empty\n");
  EXPECT_EQ(p.OneLine(), "h: 0 must be > 0; the object is empty");
}

TEST(Validation, AppendPutsPathsUnderAPrefix) {
  Problems inner;
  inner.Add("settle_band", "0 must be finite and > 0");
  inner.Add("[2]", "must be finite");
  inner.Add("", "whole");
  Problems outer;
  outer.Append(inner, "objective.metric_options");
  EXPECT_EQ(outer.Lines(),
            "objective.metric_options.settle_band: 0 must be finite and > 0\n"
            "objective.metric_options[2]: must be finite\n"
            "objective.metric_options: whole\n");
  Problems same;
  same.Append(inner);
  EXPECT_EQ(same.list()[0].path, "settle_band");
}

TEST(Validation, ThrowIfProblemsJoinsThemInOneLine) {
  EXPECT_NO_THROW(ThrowIfProblems(Problems{}));
  Problems p;
  p.Add("h", "0 must be > 0");
  p.Add("T", "-1 must be > 0");
  try {
    ThrowIfProblems(p, "solver");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "solver: h: 0 must be > 0; T: -1 must be > 0");
  }
  try {
    ThrowIfProblems(p);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "h: 0 must be > 0; T: -1 must be > 0");
  }
}

}  // namespace
}  // namespace fotune::util
