#include "sim/model/expression_names.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cctype>
#include <stdexcept>
#include <vector>

namespace fotune::model {

void CheckFunctionNames(const mu::Parser& parser, const std::string& text,
                        const std::string& where) {
  const auto& functions = parser.GetFunDef();
  const auto word = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; };
  for (size_t i = 0; i < text.size();) {
    if (!(std::isalpha(static_cast<unsigned char>(text[i])) || text[i] == '_') ||
        (i > 0 && (word(text[i - 1]) || text[i - 1] == '.'))) {
      ++i;
      continue;
    }
    size_t end = i;
    while (end < text.size() && word(text[end])) ++end;
    size_t next = end;
    while (next < text.size() && std::isspace(static_cast<unsigned char>(text[next]))) ++next;
    const std::string name = text.substr(i, end - i);
    if (next < text.size() && text[next] == '(' && functions.count(name) == 0) {
      std::vector<std::string> known;
      for (const auto& [f, callback] : functions) known.push_back(f);
      throw std::invalid_argument(fmt::format("{}: unknown function '{}' in '{}' (functions: {})",
                                              where, name, text, fmt::join(known, ", ")));
    }
    i = end;
  }
}

}  // namespace fotune::model
