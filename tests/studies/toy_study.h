// A toy CPU-bound study shared by the engine tests and the kill-test helper (study_kill_helper):
// each trial seeds std::mt19937_64 with its seed and does floating-point work, so that any
// dependence on the thread or the order of trials would show in the results.
#pragma once

#include "studies/engine/engine.h"

namespace fotune::studies::testing {

// The result of trial `context` with `work` iterations.
nlohmann::json ToyTrial(const TrialContext& context, int work);

// A study of `trial_count` toy trials; `delay_ms` > 0 makes each trial also sleep (not part of
// the definition: it changes no result).
Study MakeToyStudy(int trial_count, int work, uint64_t seed, int delay_ms = 0);

}  // namespace fotune::studies::testing
