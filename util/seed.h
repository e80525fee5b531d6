// Seeds of independent streams: the (index+1)-th output of splitmix64 started at `seed` (Steele,
// Lea, Flood 2014; the seeding generator of xoshiro). Distinct for distinct indices of one seed,
// well mixed even for seeds 0, 1, 2. The study engine's trial seeds (studies/engine/engine.h
// TrialSeed) and a robust objective's scenario seeds (tuning/robust.h) are both this function, so
// scenario i of a robust objective with seed S is the case drawn by trial i of a montecarlo study
// with seed S and the same uncertainty. Requires index >= 0. Pure, thread-safe.
#pragma once

#include <cstdint>

namespace fotune::util {

inline uint64_t SplitMix64Seed(uint64_t seed, int index) {
  uint64_t z = seed + 0x9e3779b97f4a7c15ULL * (static_cast<uint64_t>(index) + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace fotune::util
