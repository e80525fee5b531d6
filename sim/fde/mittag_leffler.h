// The two-parameter Mittag-Leffler function for real arguments,
//
//   E_{alpha,beta}(z) = sum_{k >= 0} z^k / Gamma(alpha k + beta).
//
// y(t) = E_{alpha,1}(-lambda t^alpha) solves the Caputo relaxation equation D^alpha y = -lambda y,
// y(0) = 1, which makes the function the reference solution of the FDE solver tests. Closed
// forms: E_{1,1}(z) = exp(z), E_{1,2}(z) = (exp(z) - 1) / z, E_{1/2,1}(-x) = exp(x^2) erfc(x),
// E_{2,1}(-x^2) = cos x, E_{2,1}(x^2) = cosh x, E_{2,2}(-x^2) = sin(x) / x,
// E_{a,b}(0) = 1 / Gamma(b).
//
// DOMAIN. 0 < alpha <= 2; 0 < beta <= min(100, alpha + 4 + 2e4 alpha) (the second bound only
// bites for alpha < 0.005 and caps the cost of large beta, see below); z any finite real. For
// z > 0 the value grows like exp(z^(1/alpha)) / alpha and is +inf once that passes the double
// range (z^(1/alpha) ~ 709); for z -> -inf it tends to 0 algebraically for alpha < 2
// (E_{1,1} = exp underflows) and oscillates for alpha = 2. Anything else, NaN included, throws
// std::invalid_argument naming the argument and its range, e.g. "MittagLeffler: alpha = 2.5 is
// outside (0, 2]".
//
// ALGORITHM.
//  * z = 0: 1 / Gamma(beta). alpha = beta = 1: std::exp(z).
//  * Power series where it converges fast: |z| <= 1/2, or when the ratio of its first two terms
//    |z| Gamma(beta) / Gamma(beta + alpha) is <= 0.9 (<= 0.99 for z > 0 or beta > alpha + 4).
//    The term ratios decrease with k (log Gamma is convex), which bounds the tail; double for
//    |z| <= 1, long double beyond.
//  * Otherwise Garrappa's optimal parabolic contour (OPC) method. E_{alpha,beta}(z) is the
//    inverse Laplace transform of F(s) = s^(alpha-beta) / (s^alpha - z) at t = 1. The Bromwich
//    line is deformed into the parabola s(u) = mu (1 + iu)^2 and the integral discretised by
//    the trapezoidal rule u_k = k h, |k| <= N (for real z only k = 0..N are evaluated). The
//    singularities of F on the principal sheet are the branch point s = 0 and the poles
//    s^alpha = z: a conjugate pair at |z|^(1/alpha) exp(+-i pi/alpha) for z < 0, alpha > 1, and
//    z^(1/alpha) for z > 0 (poles on the negative axis, as for alpha = 1, are enclosed by every
//    parabola). The parabola through s has mu = phi(s) = (Re s + |s|) / 2, so the poles cut the
//    mu axis into a bounded and an unbounded region; in each, mu, h and N follow from the
//    paper's balancing of discretisation, truncation and round-off errors (1e-15 targeted,
//    exp(mu) eps kept below it; relaxed tenfold steps when no region qualifies, which happens
//    for strong origin singularities and still measures below 1e-13), and the region with
//    fewer nodes is used. Poles right of the parabola add residues (1/alpha) s^(1-beta) exp(s),
//    computed in long double (for large |z| Im s is a large phase). N is 27 to ~130 typically,
//    at most ~400.
//  * Around the contour, the exact recurrence E_{a,b}(z) = 1/Gamma(b) + z E_{a,b+a}(z) applied
//    K times: E_{a,b}(z) = -sum_{k=1}^{K} z^-k / Gamma(b - a k) + z^-K E_{a,b-aK}(z), with the
//    contour evaluating the last term. For z < 0, K (1 to 6) takes the leading asymptotic terms
//    out of the integral, whose round-off is ~1e-16/|z| in absolute terms: without this,
//    values far below 1/|z| (beta = alpha, beta - alpha near a pole of Gamma, alpha near 1
//    with beta near 0) lose up to 4 digits at |z| = 1e4. For beta > alpha + 4, K also brings
//    the strength of the origin singularity down to what the contour parameters handle (one
//    step per alpha: the cost bound above). beta - k alpha and 1/Gamma of it are formed in
//    long double.
//
// ACCURACY, measured against 30-digit references (mpmath: power series in enough digits to
// absorb its cancellation, 1F1 for alpha = 1, asymptotic series plus residues for
// |z|^(1/alpha) >= 60, cross-checked against each other) on 11,500 points: alpha in
// {0.001, ..., 0.999, 1, 1.0001, ..., 1.999, 2} plus random alpha in [0.01, 2], beta in
// [1e-6, 100], z in [-1e8, -0.3] and (0, 1e3]:
//  * z <= 0, where |E| is at least a tenth of its natural size (max of 1/Gamma(beta),
//    |1/(z Gamma(beta - alpha))|, the residue modulus): relative error <= 1.1e-13 for
//    alpha >= 0.01 and beta in [0.01, 10], <= 4.2e-13 overall (alpha = 0.001); typically
//    1e-16 to 1e-14.
//  * near zeros of E (beta < alpha, or alpha > 1; 912 points): absolute error <= 2e-14 times
//    that natural size, e.g. 1.8e-16 for cos x, x in [0, 20].
//  * z > 0: relative error <= 2.2e-14 for alpha >= 0.01, <= 7e-13 for alpha down to 1e-4, on top
//    of the conditioning of exp(z^(1/alpha)) itself (~z^(1/alpha) eps / alpha).
// Cost: ~1 us per call on the series, ~3-4 us on the contour, up to ~10 ms for large beta with
// alpha < 0.01 (each recurrence step is a long double Gamma).
//
// Reference: R. Garrappa, "Numerical evaluation of two and three parameter Mittag-Leffler
// functions", SIAM J. Numer. Anal. 53(3) (2015) 1350-1369, doi:10.1137/140971191.
#pragma once

namespace fotune::fde {

// E_{alpha,beta}(z) = sum_k z^k / Gamma(alpha k + beta) for 0 < alpha <= 2,
// 0 < beta <= min(100, alpha + 4 + 2e4 alpha) and finite real z. Throws std::invalid_argument
// outside that domain (see above).
double MittagLeffler(double alpha, double beta, double z);

}  // namespace fotune::fde
