// The optimiser settings a study section may give beside the names of its optimizers: the
// pagmo: ones ("population", "generations", "algorithm_options"; tuning/pagmo_algorithms.h).
#pragma once

#include <string>
#include <vector>

#include "sim/io/json_reader.h"
#include "tuning/optimizer.h"

namespace fotune::studies {

// Reads the section's "population" (in [1, 100000]), "generations" (in [0, 100000]) and
// "algorithm_options" ({name: number}) into `settings`, refusing a key that one of `optimizers`
// does not use ("study.multistart.population: nlopt:LN_COBYLA (optimizers[0]) does not use it"),
// then makes every optimizer with `settings`: a setting one refuses is reported under the
// section's path ("study.multistart.population: 4 must be in [7, 100000] ...").
void ReadOptimizerSettings(const io::JsonReader& section,
                           const std::vector<std::string>& optimizers,
                           const std::string& optimizers_path, tuning::OptimizerSettings& settings);

}  // namespace fotune::studies
