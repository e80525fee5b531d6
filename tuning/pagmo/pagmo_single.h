// Inside libfotune_pagmo.so: the single-objective evolutions of the module's table
// (tuning/internal/pagmo_module.h, PagmoApi::evolve_single).
#pragma once

#include "tuning/internal/pagmo_module.h"

namespace fotune::tuning::internal {

unsigned EvolveSingle(const PagmoSingleRequest& request);

}  // namespace fotune::tuning::internal
