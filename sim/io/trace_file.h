// trace.csv: a header line of column names, then one line per sampled instant, comma separated.
//
//   t,x1,x2,x3,xh1,...
//   0,0.8,-2,1,0,...
//   0.01,0.8003402218830153,...
//
// Numbers are written in the shortest form that reads back to the same double (fmt's "{}":
// 0.1 as "0.1", 1/3 as "0.3333333333333333"; inf and nan as "inf", "-inf", "nan"), so
// ReadTraceCsv(WriteTraceCsv(rows)) gives the same doubles bit for bit (nan's payload aside).
// Not thread-safe with respect to the stream; otherwise stateless.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

namespace fotune::io {

struct TraceTable {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;  // each row has columns.size() values
};

// The file's text: the header and the rows. Throws std::invalid_argument when a row's size
// differs from the number of columns.
std::string TraceCsv(const std::vector<std::string>& columns,
                     const std::vector<std::vector<double>>& rows);
// TraceCsv written to `out`.
void WriteTraceCsv(std::ostream& out, const std::vector<std::string>& columns,
                   const std::vector<std::vector<double>>& rows);

// Reads what WriteTraceCsv wrote (any decimal or exponent form of a double is accepted).
// Throws std::invalid_argument naming the line and column of a field that is not a number or a
// row whose field count differs from the header's.
TraceTable ReadTraceCsv(std::istream& in);

}  // namespace fotune::io
