#include "sim/io/trace_file.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/model/closed_loop.h"
#include "sim/model/simulation.h"

namespace fotune::io {
namespace {

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

TraceTable RoundTrip(const std::vector<std::string>& columns,
                     const std::vector<std::vector<double>>& rows) {
  std::stringstream csv;
  WriteTraceCsv(csv, columns, rows);
  return ReadTraceCsv(csv);
}

// Values whose 10- or 15-digit forms do not read back to the same double, the extremes and the
// signed zero: every one reads back with the same bits.
TEST(TraceFile, EveryDoubleReadsBackBitForBit) {
  using limits = std::numeric_limits<double>;
  const std::vector<double> values = {0.1 + 0.2,
                                      1.0 / 3.0,
                                      -2.0 / 3.0,
                                      0.8003402218830153,
                                      1e-300,
                                      -0.0,
                                      limits::min(),
                                      limits::denorm_min(),
                                      limits::max(),
                                      -limits::max(),
                                      limits::infinity(),
                                      -limits::infinity(),
                                      std::nextafter(1.0, 2.0),
                                      123456789.12345678,
                                      5e-324};
  const TraceTable back = RoundTrip({"v"}, [&] {
    std::vector<std::vector<double>> rows;
    for (double v : values) rows.push_back({v});
    return rows;
  }());
  ASSERT_EQ(back.columns, std::vector<std::string>{"v"});
  ASSERT_EQ(back.rows.size(), values.size());
  for (size_t k = 0; k < values.size(); ++k) {
    EXPECT_TRUE(SameBits(back.rows[k][0], values[k])) << k << ": " << values[k];
  }
}

TEST(TraceFile, NumbersAreShortest) {
  std::stringstream csv;
  WriteTraceCsv(csv, {"t", "x"}, {{0.0, 0.1}, {0.01, -2.0}});
  EXPECT_EQ(csv.str(), "t,x\n0,0.1\n0.01,-2\n");
}

// The paper's case over 0.5 s: the trace read back from trace.csv is the simulated one, bit for
// bit, in every column and row.
TEST(TraceFile, PaperCaseTraceReadsBackBitForBit) {
  const std::vector<model::DisturbanceTerm> d = {
      {1, 1, 0, 0, ""}, {1, 0.5, 0, 0, ""}, {1, 2, 0, 0, ""}};
  const model::ClosedLoop loop(model::Plant::ChuaHartley(d), model::PaperGains(),
                               model::Reference{}, 0.98, model::FilterKind::kNonlinear);
  fde::FdeOptions o;
  o.alpha = 0.98;
  o.final_time_s = 0.5;
  o.step_s = 1e-3;
  const model::SimulationResult r =
      model::Simulate(loop, Eigen::Vector3d(0.8, -2.0, 1.0), o, model::SimulationOptions{});
  ASSERT_EQ(r.trace.size(), 51u);
  const TraceTable back = RoundTrip(r.trace_columns, r.trace);
  EXPECT_EQ(back.columns, r.trace_columns);
  ASSERT_EQ(back.rows.size(), r.trace.size());
  long different = 0;
  for (size_t k = 0; k < r.trace.size(); ++k) {
    ASSERT_EQ(back.rows[k].size(), r.trace[k].size());
    for (size_t c = 0; c < r.trace[k].size(); ++c) {
      different += SameBits(back.rows[k][c], r.trace[k][c]) ? 0 : 1;
    }
  }
  EXPECT_EQ(different, 0);
}

TEST(TraceFile, RefusesARowOfTheWrongSize) {
  std::stringstream csv;
  EXPECT_THROW(WriteTraceCsv(csv, {"t", "x"}, {{0.0}}), std::invalid_argument);
}

TEST(TraceFile, ReadingNamesTheBadField) {
  std::stringstream csv("t,x\n0,1\n0.01,abc\n");
  try {
    ReadTraceCsv(csv);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "trace line 3 column 2: not a number");
  }
  std::stringstream short_row("t,x\n0\n");
  EXPECT_THROW(ReadTraceCsv(short_row), std::invalid_argument);
}

}  // namespace
}  // namespace fotune::io
