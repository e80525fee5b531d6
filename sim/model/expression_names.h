// The names an expression may use (plants, disturbances, references): a call of a function that
// muparser does not define is refused naming it, instead of muparser's "Unexpected parenthesis".
#pragma once

#include <muParser.h>

#include <string>

namespace fotune::model {

// Throws std::invalid_argument "<where>: unknown function 'sinn' (functions: ...)" when `text`
// calls a name (an identifier followed by '(') that `parser` has no function for.
void CheckFunctionNames(const mu::Parser& parser, const std::string& text,
                        const std::string& where);

}  // namespace fotune::model
