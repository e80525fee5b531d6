#include "sim/io/json_reader.h"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <stdexcept>
#include <vector>

namespace fotune::io {

namespace {

std::string Describe(const nlohmann::json& v) {
  std::string s = v.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return ValidUtf8(s);
}

}  // namespace

std::string ValidUtf8(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const size_t n = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
    bool ok = n > 0 && i + n <= s.size();
    for (size_t k = 1; ok && k < n; ++k) ok = (static_cast<unsigned char>(s[i + k]) >> 6) == 2;
    if (ok) {
      out.append(s, i, n);
      i += n;
    } else {
      out += '?';
      ++i;
    }
  }
  return out;
}

nlohmann::json ParseJsonText(const std::string& text, const std::string& what) {
  if (const size_t nul = text.find('\0'); nul != std::string::npos) {
    throw std::invalid_argument(fmt::format(
        "{}: invalid JSON: a NUL byte at offset {} (the file must be UTF-8 text)", what, nul));
  }
  // Keys seen in each open object, innermost last (duplicates are refused, not "last wins").
  std::vector<std::set<std::string>> open_objects;
  std::vector<std::string> path;  // the keys leading to the current value, for messages
  const nlohmann::json::parser_callback_t check =
      [&](int depth, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
        using Event = nlohmann::json::parse_event_t;
        if (depth > kMaxJsonDepth) {
          throw std::invalid_argument(
              fmt::format("{}: invalid JSON: nested deeper than {} levels", what, kMaxJsonDepth));
        }
        if (event == Event::object_start) {
          open_objects.emplace_back();
        } else if (event == Event::object_end && !open_objects.empty()) {
          open_objects.pop_back();
        } else if (event == Event::key && !open_objects.empty()) {
          const std::string key = parsed.get<std::string>();
          if (!open_objects.back().insert(key).second) {
            throw std::invalid_argument(
                fmt::format("{}: invalid JSON: key \"{}\" appears twice in one object", what, key));
          }
        }
        return true;
      };
  try {
    return nlohmann::json::parse(text, check, /*allow_exceptions=*/true,
                                 /*ignore_comments=*/false);
  } catch (const nlohmann::json::out_of_range& e) {
    // Numbers beyond double's range (1e309) and the like.
    throw std::invalid_argument(fmt::format("{}: invalid JSON: {}", what, ValidUtf8(e.what())));
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(fmt::format("{}: invalid JSON: {}", what, ValidUtf8(e.what())));
  }
}

nlohmann::json ReadJsonFile(const std::string& path, const std::string& what) {
  if (path.find('\0') != std::string::npos) {
    throw std::invalid_argument(fmt::format("{}: the path holds a NUL byte", what));
  }
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw std::invalid_argument(fmt::format("{} '{}': is a directory, not a file", what, path));
  }
  const auto too_large = [&] {
    return std::invalid_argument(
        fmt::format("{} '{}': larger than the limit of {} MiB for an "
                    "input file",
                    what, path, kMaxInputFileBytes >> 20));
  };
  if (std::filesystem::is_regular_file(path, ec) &&
      std::filesystem::file_size(path, ec) > kMaxInputFileBytes && !ec) {
    throw too_large();  // refused before reading
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument(fmt::format("{} '{}': cannot open", what, path));
  // A bounded read: a pipe or a device (/dev/zero) stops at the limit.
  std::string text;
  char chunk[1 << 14];
  while (in.read(chunk, sizeof chunk) || in.gcount() > 0) {
    text.append(chunk, static_cast<size_t>(in.gcount()));
    if (text.size() > kMaxInputFileBytes) throw too_large();
    if (!in) break;
  }
  if (in.bad()) throw std::invalid_argument(fmt::format("{} '{}': cannot read", what, path));
  return ParseJsonText(text, fmt::format("{} '{}'", what, path));
}

double NumberAt(const nlohmann::json& value, const std::string& path) {
  if (!value.is_number()) {
    throw std::invalid_argument(
        fmt::format("{}: must be a finite number, got {}", path, Describe(value)));
  }
  const double x = value.get<double>();
  if (!std::isfinite(x)) throw std::invalid_argument(fmt::format("{}: must be finite", path));
  return x;
}

JsonReader::JsonReader(const nlohmann::json& value, std::string path)
    : value_(value), path_(std::move(path)) {
  if (!value_.is_object()) {
    throw std::invalid_argument(
        fmt::format("{}: must be an object, got {}", path_, Describe(value_)));
  }
}

bool JsonReader::Has(const std::string& key) const {
  read_.insert(key);  // a key the reader asks about is one it accepts (Finish's allowed list)
  return value_.contains(key);
}

std::string JsonReader::PathOf(const std::string& key) const { return path_ + "." + key; }

const nlohmann::json& JsonReader::Raw(const std::string& key) const {
  read_.insert(key);
  if (!value_.contains(key)) {
    throw std::invalid_argument(fmt::format("{}: is required", PathOf(key)));
  }
  return value_.at(key);
}

void JsonReader::Ignore(const std::string& key) const { read_.insert(key); }

double JsonReader::Number(const std::string& key) const { return NumberAt(Raw(key), PathOf(key)); }

double JsonReader::Number(const std::string& key, double fallback) const {
  read_.insert(key);
  return Has(key) ? Number(key) : fallback;
}

std::string PositiveProblem(double x) {
  // Normal, not only > 0: a reciprocal or a margin (bound - v) / bound of a denormal is inf.
  if (x > 0.0 && std::isnormal(x)) return "";
  if (x > 0.0) {
    return fmt::format("must be > 0 and at least {:g} (the smallest normal double), got {}",
                       std::numeric_limits<double>::min(), x);
  }
  return fmt::format("must be > 0, got {}", x);
}

double JsonReader::Positive(const std::string& key) const {
  const double x = Number(key);
  if (const std::string problem = PositiveProblem(x); !problem.empty()) {
    throw std::invalid_argument(fmt::format("{}: {}", PathOf(key), problem));
  }
  return x;
}

int JsonReader::Integer(const std::string& key, int fallback, int min, int max) const {
  read_.insert(key);
  if (!Has(key)) return fallback;
  const nlohmann::json& v = value_.at(key);
  if (!v.is_number_integer()) {
    throw std::invalid_argument(fmt::format("{}: must be an integer in [{}, {}], got {}",
                                            PathOf(key), min, max, Describe(v)));
  }
  const long long x = v.get<long long>();
  if (x < min || x > max) {
    throw std::invalid_argument(
        fmt::format("{}: {} is outside the allowed range [{}, {}]", PathOf(key), x, min, max));
  }
  return static_cast<int>(x);
}

std::string JsonReader::String(const std::string& key) const {
  const nlohmann::json& v = Raw(key);
  if (!v.is_string()) {
    throw std::invalid_argument(
        fmt::format("{}: must be a string, got {}", PathOf(key), Describe(v)));
  }
  return v.get<std::string>();
}

std::string JsonReader::String(const std::string& key, const std::string& fallback) const {
  read_.insert(key);
  return Has(key) ? String(key) : fallback;
}

std::string FileNameProblem(const std::string& name) {
  if (name.empty() || name.size() > 64) {
    return fmt::format("must have 1 to 64 characters, got {}", name.size());
  }
  for (const char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '.' || c == '-';
    if (!ok) {
      return fmt::format("'{}' may hold only letters, digits, '_', '.' and '-' (it names files)",
                         name);
    }
  }
  if (name.front() == '.' || name.front() == '-') {
    return fmt::format("'{}' must not start with '.' or '-'", name);
  }
  return "";
}

std::string JsonReader::FileName(const std::string& key) const {
  const std::string name = String(key);
  if (const std::string problem = FileNameProblem(name); !problem.empty()) {
    throw std::invalid_argument(fmt::format("{}: {}", PathOf(key), problem));
  }
  return name;
}

std::string JsonReader::FileName(const std::string& key, const std::string& fallback) const {
  read_.insert(key);
  if (Has(key)) return FileName(key);
  if (const std::string problem = FileNameProblem(fallback); !problem.empty()) {
    throw std::invalid_argument(
        fmt::format("{} (default from the file name): {}", PathOf(key), problem));
  }
  return fallback;
}

std::string JsonReader::Choice(const std::string& key, const std::vector<std::string>& valid,
                               const std::string& fallback) const {
  const std::string s = String(key, fallback);
  for (const auto& v : valid) {
    if (v == s) return s;
  }
  throw std::invalid_argument(
      fmt::format("{}: unknown value '{}' (valid: {})", PathOf(key), s, fmt::join(valid, ", ")));
}

bool JsonReader::Boolean(const std::string& key, bool fallback) const {
  read_.insert(key);
  if (!Has(key)) return fallback;
  const nlohmann::json& v = value_.at(key);
  if (!v.is_boolean()) {
    throw std::invalid_argument(
        fmt::format("{}: must be true or false, got {}", PathOf(key), Describe(v)));
  }
  return v.get<bool>();
}

std::vector<double> JsonReader::Numbers(const std::string& key, int size) const {
  const nlohmann::json& v = Raw(key);
  if (!v.is_array()) {
    throw std::invalid_argument(
        fmt::format("{}: must be an array of numbers, got {}", PathOf(key), Describe(v)));
  }
  if (size >= 0 && v.size() != static_cast<size_t>(size)) {
    throw std::invalid_argument(
        fmt::format("{}: has {} entries, must have {}", PathOf(key), v.size(), size));
  }
  std::vector<double> out;
  out.reserve(v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    out.push_back(NumberAt(v[i], fmt::format("{}[{}]", PathOf(key), i)));
  }
  return out;
}

std::vector<double> JsonReader::PositiveNumbers(const std::string& key, int size) const {
  std::vector<double> out = Numbers(key, size);
  for (size_t i = 0; i < out.size(); ++i) {
    if (const std::string problem = PositiveProblem(out[i]); !problem.empty()) {
      throw std::invalid_argument(fmt::format("{}[{}]: {}", PathOf(key), i, problem));
    }
  }
  return out;
}

void JsonReader::Finish() const {
  for (auto it = value_.begin(); it != value_.end(); ++it) {
    if (!read_.count(it.key())) {
      throw std::invalid_argument(
          fmt::format("{}: unknown key (allowed: {})", PathOf(it.key()), fmt::join(read_, ", ")));
    }
  }
}

}  // namespace fotune::io
