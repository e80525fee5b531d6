#include "studies/kinds/optimizer_settings.h"

#include <fmt/format.h>

#include <stdexcept>

namespace fotune::studies {

void ReadOptimizerSettings(const io::JsonReader& section,
                           const std::vector<std::string>& optimizers,
                           const std::string& optimizers_path,
                           tuning::OptimizerSettings& settings) {
  settings.population = section.Integer("population", settings.population, 1, 100000);
  settings.generations = section.Integer("generations", settings.generations, 0, 100000);
  if (section.Has("algorithm_options")) {
    const std::string path = section.PathOf("algorithm_options");
    const nlohmann::json& o = section.Raw("algorithm_options");
    if (!o.is_object()) {
      throw std::invalid_argument(path + ": must be an object {name: number}");
    }
    for (const auto& [name, value] : o.items()) {
      if (!value.is_number()) {
        throw std::invalid_argument(
            fmt::format("{}.{}: {} must be a number", path, name, value.dump()));
      }
      settings.algorithm_options[name] = value.get<double>();
    }
  }
  for (size_t k = 0; k < optimizers.size(); ++k) {
    std::unique_ptr<tuning::Optimizer> optimizer;
    try {
      optimizer = tuning::MakeOptimizer(optimizers[k], settings);
    } catch (const std::invalid_argument& e) {
      std::string m = e.what();  // the settings' paths, "max_evaluations" as the file says it
      for (size_t at; (at = m.find("max_evaluations")) != std::string::npos;) {
        m.replace(at, 15, "max_evals");
      }
      throw std::invalid_argument(fmt::format("{}.{}", section.path(), m));
    }
    for (const char* key : {"population", "generations", "algorithm_options"}) {
      if (section.Has(key) && !optimizer->UsesSetting(key)) {
        throw std::invalid_argument(fmt::format("{}: {} ({}[{}]) does not use it",
                                                section.PathOf(key), optimizers[k], optimizers_path,
                                                k));
      }
    }
  }
}

}  // namespace fotune::studies
