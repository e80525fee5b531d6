// The methods of FdeSolver as strategies chosen by name: one step of each product-integration
// rule, given the history of f_j = F(t_j, X_j), j < n (history.h). FdeSolver (solver.h) keeps
// the loop, the status, the divergence check and the observer; a Stepper only computes X_n.
//
// Methods, in the order of their table (Methods()):
//  - "pi1-explicit": product rectangle rule, X_n = X0 + h^a sum_{j<n} b_{n-1-j} f_j. Order 1.
// (h^a, the weights and their order per component when components have their own orders:
// ComponentWeights.)
//  - "pece":         rectangle predictor, product-trapezoidal corrector applied corrector_passes
//                    times (the final evaluation is the solver's). Order min(2, 1 + m a).
//  - "pi2-implicit": product trapezoidal rule, solved by (simplified) Newton's method. Order 2.
// The weights (weights.h) are the lagged rectangle kernel w_m = b_{m-1} and the trapezoidal
// kernel w_m = a_m; each method reads the ones its table row names.
//
// Thread safety: a Stepper holds per-run scratch; one thread at a time.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "sim/fde/history.h"

namespace fotune::fde {

struct FdeOptions;
struct FdeSystem;
struct SolveSummary;

enum class Method { kPi1Explicit, kPece, kPi2Implicit };

// The weights a method reads, built once per solver: the kernels go to the history, the rest to
// the stepper.
struct MethodKernels {
  std::vector<std::vector<double>> kernels;  // lags 0..N each
  KernelOrigin origin;                       // alpha and one basis per kernel (for "soe")
  int rectangle = -1;                        // index of w_m = b_{m-1} in kernels, or -1
  int trapezoid = -1;                        // index of w_m = a_m in kernels, or -1
  double a0 = 0.0;                           // trapezoidal a_0 (trapezoid only)
  std::vector<double> start_correction;      // at_m - a_m, m = 0..N: the f_0 term (trapezoid)
};

// What a stepper reads per component i of X, for components of their own orders alpha_i
// (components of one order form a group, whose MethodKernels give a_0 and the start correction):
// h^alpha_i, h^alpha_i a_0(alpha_i) and the start correction of the component's group. Every
// product is formed as the one-order expression (h^a, then h^a * a_0), so components of one
// order get the bits a one-order run gives them.
struct ComponentWeights {
  int rectangle = -1;                                 // kernel indices, as MethodKernels'
  int trapezoid = -1;                                 // (the same for every group)
  Eigen::VectorXd ha;                                 // h^alpha_i
  Eigen::VectorXd ha_a0;                              // h^alpha_i a_0 (trapezoid only)
  std::vector<int> group;                             // group of component i
  std::vector<std::vector<double>> start_correction;  // per group: at_m - a_m, m = 0..N

  // out[i] = the start correction of component i's group at step n (out sized dim).
  void StartCorrection(int n, Eigen::VectorXd& out) const;
};

// The weights of components of orders alphas[group[i]] from the kernels of each group
// (kernels[g] = MakeMethodKernels(method, alphas[g], N)) and the step h.
ComponentWeights MakeComponentWeights(const std::vector<const MethodKernels*>& kernels,
                                      const std::vector<double>& alphas,
                                      const std::vector<int>& group, double h);

// What every step of one run reads.
struct RunInputs {
  const FdeSystem& system;
  const Eigen::VectorXd& x0;
  const Eigen::VectorXd& f0;  // F(0, X0)
};

class Stepper {
 public:
  virtual ~Stepper() = default;

  // Called at the start of every run (forgets state kept across steps).
  virtual void Begin() {}

  // Computes X_n at t = n h from the history of f_0 .. f_{n-1}: `x` holds X_{n-1} on entry and
  // X_n on return. Counts its evaluations of F and of the Jacobian in `summary`. Returns why no
  // X_n was found (only pi2-implicit can fail: Newton did not converge), else nullopt.
  virtual std::optional<std::string> Step(const RunInputs& run, int n, double t,
                                          const History& history, Eigen::VectorXd& x,
                                          SolveSummary& summary) = 0;
};

// One row of the table of methods.
struct MethodInfo {
  const char* name;  // as written in the case file's solver.method and --method
  Method method;
  bool uses_rectangle;  // reads the lagged rectangle kernel
  bool uses_trapezoid;  // reads the trapezoidal kernel
  // Theoretical order of convergence for smooth solutions.
  double (*order)(double alpha, int corrector_passes);
  // The stepper for validated options and the weights of each component (MakeComponentWeights).
  std::unique_ptr<Stepper> (*make)(const FdeOptions& options, const ComponentWeights& weights);
};

// The table: pi1-explicit, pece, pi2-implicit (the order of messages and help texts).
std::span<const MethodInfo> Methods();
// The names of the table, in its order.
std::vector<std::string> MethodNames();
// A name of the table; throws std::invalid_argument listing the valid names otherwise.
Method MethodFromName(const std::string& name);
const char* MethodName(Method method);
// Theoretical order of convergence for smooth solutions.
double TheoreticalOrder(Method method, double alpha, int corrector_passes);

// The kernels `method` reads, for fractional order alpha and num_steps steps.
MethodKernels MakeMethodKernels(Method method, double alpha, int num_steps);
// The stepper of `method` (options validated, weights from MakeComponentWeights over kernels of
// MakeMethodKernels(method, ...)); its state size is weights.ha.size().
std::unique_ptr<Stepper> MakeStepper(Method method, const FdeOptions& options,
                                     const ComponentWeights& weights);

}  // namespace fotune::fde
