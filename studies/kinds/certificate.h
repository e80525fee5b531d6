// The certificate kind's pure parts: the verification seed stream, its disjointness from a gain
// set's design scenarios, and the certificate numbers of a run (certificate.cc is the kind).
//
// Verification draw j of seed s is Perturb(case, uncertainty, VerificationSeed(s, j)) with
// VerificationSeed(s, j) = util::SplitMix64Seed(s, kVerificationStream + j): the splitmix64 stream
// of s from index 2^30 on, which no design draw reaches (a robust objective draws indices below
// 100000, a study's trials below 1e7). splitmix64's state s + gamma (index + 1) goes through a
// bijection and gamma is odd, so draws of one seed at different indices never share a seed: the
// verification stream of s is disjoint from every design stream of s by construction. Of another
// seed, a shared draw needs s_v + gamma (2^30 + j + 1) = s_d + gamma (i + 1) mod 2^64, which
// SharesADrawWithDesign decides exactly (one multiplication by gamma's inverse mod 2^64).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <vector>

namespace fotune::studies {

// The first index of the verification stream, and the most samples a certificate draws.
inline constexpr int kVerificationStream = 1 << 30;
inline constexpr int kCertificateMaxSamples = 1000000;
// The failing samples a certificate lists (their count is always given).
inline constexpr int kCertificateListedFailures = 100;

uint64_t VerificationSeed(uint64_t seed, int index);

// Whether verification draw j < samples of `seed` has the seed of design draw i < design_samples
// of `design_seed` (robust.h: draw i is util::SplitMix64Seed(design_seed, i)) for some i, j.
bool SharesADrawWithDesign(uint64_t seed, int samples, uint64_t design_seed, int design_samples);

// The certificate of sampling results (RunSample's, each with "sample", "index" and "draw_seed"),
// by index: SampleSummary's fields plus confidence, wilson and clopper_pearson [lo, hi] at it,
// target_lower_bound, target_met (Wilson's lower bound >= target), samples_needed_if_all_pass
// {wilson, clopper_pearson} and failing {count, samples: the first kCertificateListedFailures as
// {index, draw_seed, failed_checks, sample (the drawn values)}}.
nlohmann::json CertificateResult(const std::vector<const nlohmann::json*>& samples,
                                 double envelope_dt_s, double confidence, double target);

}  // namespace fotune::studies
