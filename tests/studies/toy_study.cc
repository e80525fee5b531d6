#include "tests/studies/toy_study.h"

#include <chrono>
#include <cmath>
#include <random>
#include <thread>

namespace fotune::studies::testing {

nlohmann::json ToyTrial(const TrialContext& context, int work) {
  std::mt19937_64 rng(context.seed);
  std::uniform_real_distribution<double> uniform(-2.0, 2.0);
  // A crude random search on a Rosenbrock-like function: order-dependent sums, so any
  // difference in the seed or the evaluation order changes the bits.
  double best = HUGE_VAL, sum = 0.0;
  double best_x = 0.0, best_y = 0.0;
  for (int k = 0; k < work; ++k) {
    const double x = uniform(rng), y = uniform(rng);
    const double f = std::pow(1.0 - x, 2) + 100.0 * std::pow(y - x * x, 2) + std::sin(x * y);
    sum += f * std::exp(-1e-3 * k);
    if (f < best) {
      best = f;
      best_x = x;
      best_y = y;
    }
  }
  return {{"index", context.index},
          {"best", {{"f", best}, {"x", {best_x, best_y}}}},
          {"weighted_sum", sum},
          {"label", "toy, trial " + std::to_string(context.index)}};
}

Study MakeToyStudy(int trial_count, int work, uint64_t seed, int delay_ms) {
  Study study;
  study.name = "toy";
  study.definition = {{"kind", "toy"}, {"work", work}};
  study.seed = seed;
  study.trial_count = trial_count;
  study.run = [work, delay_ms](const TrialContext& context) {
    if (delay_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    return ToyTrial(context, work);
  };
  study.summarize = [](const std::vector<std::optional<TrialRecord>>& trials) {
    double best = HUGE_VAL;
    int best_trial = -1;
    for (const auto& record : trials) {  // serial, in index order
      if (record && record->ok && record->result["best"]["f"].get<double>() < best) {
        best = record->result["best"]["f"].get<double>();
        best_trial = record->trial;
      }
    }
    return nlohmann::json{{"best_f", best}, {"best_trial", best_trial}};
  };
  return study;
}

}  // namespace fotune::studies::testing
