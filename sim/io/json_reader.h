// Path-aware reading of JSON input files: every error names its JSON path and what is allowed,
// and keys that the reader never asked for are reported as unknown (typos must not pass).
//
//   JsonReader root(json, "gains");                 // errors read "gains.r[2]: must be ..."
//   std::vector<double> r = root.Numbers("r", n);   // exactly n finite numbers
//   double omega = root.Number("omega", 0.1);       // optional, with default
//   root.Finish();                                  // throws on keys never read
//
// All errors are std::invalid_argument. A reader is cheap; nested objects get their own reader.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace fotune::io {

// Input files nest no deeper than this (a deeper file is refused before it can exhaust a stack).
inline constexpr int kMaxJsonDepth = 64;
// Input files are at most this large (64 MiB): a larger file, or a pipe or device that gives more,
// is refused before it is parsed.
inline constexpr size_t kMaxInputFileBytes = size_t{64} << 20;

// Reads and parses a JSON file; `what` names it in errors ("case file"). Throws
// std::invalid_argument, naming the file, when it is missing, a directory or unreadable, and on
// every way its text can fail to be one clean JSON document: a syntax error (with line and
// column), invalid UTF-8, a NUL byte, bytes after the document, a number beyond double's range
// (1e309), a key that appears twice in one object, nesting deeper than kMaxJsonDepth, more than
// kMaxInputFileBytes, or a NUL byte in the path.
nlohmann::json ReadJsonFile(const std::string& path, const std::string& what);
// The same checks on text already read; `what` names it in errors.
nlohmann::json ParseJsonText(const std::string& text, const std::string& what);
// `s` with every byte that is not part of a valid UTF-8 sequence as '?': for a message that
// quotes input bytes (Python cannot raise a message that is not UTF-8).
std::string ValidUtf8(const std::string& s);

// "" when x is a positive normal double (> 0 and at least 2.2e-308), else what is wrong: the one
// rule of every number that must be "> 0" (JsonReader::Positive, PositiveNumbers).
std::string PositiveProblem(double x);

class JsonReader {
 public:
  // `value` must be an object (else throws "<path>: must be an object").
  JsonReader(const nlohmann::json& value, std::string path);

  // Whether the key is present; a key asked about is an accepted key (Finish lists it).
  bool Has(const std::string& key) const;
  // The path of a key, for messages: "gains.r".
  std::string PathOf(const std::string& key) const;

  // A finite number. Without default the key is required.
  double Number(const std::string& key) const;
  double Number(const std::string& key, double fallback) const;
  // A number with bounds checked: lower < x (or <=), x < upper (or <=); message shows the range.
  double Positive(const std::string& key) const;
  int Integer(const std::string& key, int fallback, int min, int max) const;
  std::string String(const std::string& key) const;
  std::string String(const std::string& key, const std::string& fallback) const;
  // A name that becomes part of a file or directory name (a study, a compare variant): 1 to 64
  // characters from [A-Za-z0-9_.-], not starting with '.' or '-', so it cannot leave the
  // output folder ("../x"), hide a file or read as an option. Without fallback it is required.
  std::string FileName(const std::string& key) const;
  std::string FileName(const std::string& key, const std::string& fallback) const;
  // A string from a fixed set; the message lists the valid ones.
  std::string Choice(const std::string& key, const std::vector<std::string>& valid,
                     const std::string& fallback) const;
  bool Boolean(const std::string& key, bool fallback) const;
  // An array of finite numbers; size checked when size >= 0.
  std::vector<double> Numbers(const std::string& key, int size = -1) const;
  // An array of positive numbers (> 0).
  std::vector<double> PositiveNumbers(const std::string& key, int size = -1) const;
  // The raw value (for nested objects/arrays); marks the key as read.
  const nlohmann::json& Raw(const std::string& key) const;
  // Marks a key as known without reading it (for example "provenance").
  void Ignore(const std::string& key) const;

  // Throws if the object has a key that was never read or ignored, naming it and listing the
  // keys read.
  void Finish() const;

  const std::string& path() const { return path_; }

 private:
  const nlohmann::json& value_;
  std::string path_;
  mutable std::set<std::string> read_;
};

// The FileName rule on a string: empty if `name` is allowed, else why not.
std::string FileNameProblem(const std::string& name);

// Helpers for values not reached through a reader (array elements).
double NumberAt(const nlohmann::json& value, const std::string& path);

}  // namespace fotune::io
