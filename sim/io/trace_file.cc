#include "sim/io/trace_file.h"

#include <fmt/format.h>

#include <charconv>
#include <istream>
#include <ostream>
#include <stdexcept>

namespace fotune::io {

std::string TraceCsv(const std::vector<std::string>& columns,
                     const std::vector<std::vector<double>>& rows) {
  fmt::memory_buffer buffer;
  buffer.reserve(24 * columns.size() * (rows.size() + 1));  // at most 24 characters a number
  for (size_t c = 0; c < columns.size(); ++c) {
    if (c > 0) buffer.push_back(',');
    buffer.append(columns[c]);
  }
  buffer.push_back('\n');
  for (size_t r = 0; r < rows.size(); ++r) {
    const std::vector<double>& row = rows[r];
    if (row.size() != columns.size()) {
      throw std::invalid_argument(
          fmt::format("trace row {}: has {} values for {} columns", r, row.size(), columns.size()));
    }
    for (size_t c = 0; c < row.size(); ++c) {
      if (c > 0) buffer.push_back(',');
      fmt::format_to(fmt::appender(buffer), "{}", row[c]);
    }
    buffer.push_back('\n');
  }
  return fmt::to_string(buffer);
}

void WriteTraceCsv(std::ostream& out, const std::vector<std::string>& columns,
                   const std::vector<std::vector<double>>& rows) {
  out << TraceCsv(columns, rows);
}

namespace {

std::vector<std::string> SplitHeader(const std::string& line) {
  std::vector<std::string> fields;
  size_t start = 0;
  for (;;) {
    const size_t comma = line.find(',', start);
    fields.push_back(line.substr(start, comma - start));
    if (comma == std::string::npos) return fields;
    start = comma + 1;
  }
}

}  // namespace

TraceTable ReadTraceCsv(std::istream& in) {
  TraceTable table;
  std::string line;
  if (!std::getline(in, line)) throw std::invalid_argument("trace line 1: no header");
  table.columns = SplitHeader(line);
  for (long number = 2; std::getline(in, line); ++number) {
    std::vector<double> row;
    row.reserve(table.columns.size());
    const char* p = line.data();
    const char* end = p + line.size();
    for (;;) {
      double value = 0.0;
      const std::from_chars_result r = std::from_chars(p, end, value);
      if (r.ec != std::errc() || (r.ptr != end && *r.ptr != ',')) {
        throw std::invalid_argument(
            fmt::format("trace line {} column {}: not a number", number, row.size() + 1));
      }
      row.push_back(value);
      if (r.ptr == end) break;
      p = r.ptr + 1;
    }
    if (row.size() != table.columns.size()) {
      throw std::invalid_argument(fmt::format("trace line {}: has {} fields, the header {}", number,
                                              row.size(), table.columns.size()));
    }
    table.rows.push_back(std::move(row));
  }
  return table;
}

}  // namespace fotune::io
