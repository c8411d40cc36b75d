// The wrapper's CVODE integrator for Co-Simulation: BDF with Newton iterations and a dense
// direct linear solver, on the exact Jacobian when one is given, else on CVODE's difference
// quotients. All SUNDIALS objects are owned here (RAII, one SUNContext per integrator); every
// return flag goes through one check() that throws IntegratorError with CVODE's own message.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace fmubif {

struct IntegratorError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class Integrator {
 public:
  // Right-hand side ydot = f(y): 0 on success, > 0 for a recoverable failure (CVODE retries
  // with a smaller step), < 0 for an unrecoverable one.
  using Rhs = std::function<int(const double* y, double* ydot)>;
  // Jacobian df/dy at y into J, column-major n x n; same return convention as Rhs.
  using Jacobian = std::function<int(const double* y, double* J)>;

  struct Options {
    double rtol = 1e-8;
    std::vector<double> atol;  // one per state
    long max_steps = 100000;   // per call of advance(): bounds the work of one communication step
    // BDF of order 3 to 5 is unstable for eigenvalues near the imaginary axis (a lightly
    // damped mode such as shimmy) once h*lambda leaves its stability region; CVODE then
    // fails error tests and cuts the step at high order. Stability limit detection lowers
    // the order instead.
    bool stability_limit_detection = true;
    // Steps between Jacobian evaluations (CVODE's default 51; Newton convergence failures
    // still force one). A difference-quotient Jacobian costs one right-hand side per state:
    // a fifth of the model calls of a kicked 12-state gear run with the default.
    // Both together, on that gear's kicked 10 s runs at rtol 1e-6: model calls 3228 -> 875
    // (V = 10 m/s), 4181 -> 1231 (30), 1513 -> 1732 (60), error against an rtol 1e-11 run
    // unchanged or smaller. Reuse alone (200 steps) was worse: at 60 m/s its error grew 150-fold.
    long jacobian_reuse_steps = 1000;
  };

  // jacobian may be empty: CVODE then forms difference quotients of rhs.
  Integrator(Rhs rhs, Jacobian jacobian, double t0, const std::vector<double>& y0,
             const Options& options);
  ~Integrator();
  Integrator(const Integrator&) = delete;
  Integrator& operator=(const Integrator&) = delete;

  // Start afresh at (t0, y0), keeping solver and tolerances (after inputs or parameters changed).
  void restart(double t0, const std::vector<double>& y0);
  // Integrate to t_out and write the state there into y. Throws IntegratorError.
  void advance(double t_out, std::vector<double>& y);

  // CVODE's counters since the integrator was created or last restarted. rhs_evals counts
  // only the integration's own right-hand sides; jacobian_rhs_evals those of its difference
  // quotient Jacobians (0 with an exact one), so that together they are the model's calls.
  struct Stats {
    long steps, rhs_evals, jacobian_evals, jacobian_rhs_evals, nonlinear_iterations,
        nonlinear_failures, error_test_failures, linear_setups;
    int last_order;
    double last_step;
  };
  Stats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fmubif
