// The Co-Simulation interface of the wrapper on the TrailingWheel model, called through its C
// API as a co-simulation master would: fmi2DoStep against the closed-form linear solution and
// against the Model Exchange interface integrated by the same CVODE at tight tolerance, a
// parameter change between steps, FMU states, failures and the mode rules of Co-Simulation.
#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>
#include <unsupported/Eigen/MatrixFunctions>

#include "check.hpp"
#include "fmi2/integrator.hpp"
#include "fmi2/model.hpp"
#include "fmi2Functions.h"

namespace {

int errors_logged = 0;
std::string last_error;

void logger(fmi2ComponentEnvironment, fmi2String, fmi2Status status, fmi2String, fmi2String message,
            ...) {
  if (status < fmi2Error) return;
  ++errors_logged;
  char buf[2048];
  va_list args;
  va_start(args, message);
  std::vsnprintf(buf, sizeof buf, message, args);
  va_end(args);
  last_error = buf;
}

fmi2CallbackFunctions callbacks{logger, nullptr, nullptr, nullptr, nullptr};

unsigned vr_of(const char* name) {
  const auto& vars = fmubif::model_spec().variables;
  for (unsigned i = 0; i < vars.size(); ++i)
    if (vars[i].name == name) return i;
  return ~0u;
}

const unsigned psi = vr_of("psi"), psi_dot = vr_of("psi_dot"), Fy = vr_of("Fy"), V = vr_of("V"),
               c3 = vr_of("c3");
const std::vector<unsigned> state_vrs{psi, psi_dot, Fy};

void set(fmi2Component c, unsigned vr, double value) {
  CHECK(fmi2SetReal(c, &vr, 1, &value) == fmi2OK);
}

std::vector<double> states(fmi2Component c) {
  std::vector<double> x(3);
  CHECK(fmi2GetReal(c, state_vrs.data(), 3, x.data()) == fmi2OK);
  return x;
}

// A Co-Simulation instance initialised at x0 and speed v; tolerance 0 leaves the FMU's default.
fmi2Component co_simulation(const std::vector<double>& x0, double v, double tolerance = 0) {
  fmi2Component c = fmi2Instantiate("cs", fmi2CoSimulation, fmubif::model_spec().guid().c_str(), "",
                                    &callbacks, fmi2False, fmi2False);
  CHECK(c != nullptr);
  CHECK(fmi2SetReal(c, state_vrs.data(), 3, x0.data()) == fmi2OK);  // states have start values
  set(c, V, v);
  CHECK(fmi2SetupExperiment(c, tolerance > 0, tolerance, 0.0, fmi2False, 0.0) == fmi2OK);
  CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
  CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
  return c;
}

// The Model Exchange interface integrated by the wrapper's own CVODE at rtol 1e-12, over
// segments (duration, V) with V set in Event Mode between them, as a reference for fmi2DoStep.
std::vector<double> model_exchange_reference(
    std::vector<double> x, const std::vector<std::pair<double, double>>& segments) {
  fmi2Component me = fmi2Instantiate("me", fmi2ModelExchange, fmubif::model_spec().guid().c_str(),
                                     "", &callbacks, fmi2False, fmi2False);
  CHECK(fmi2SetupExperiment(me, fmi2False, 0, 0, fmi2False, 0) == fmi2OK);
  CHECK(fmi2EnterInitializationMode(me) == fmi2OK);
  CHECK(fmi2ExitInitializationMode(me) == fmi2OK);
  fmi2EventInfo info;
  CHECK(fmi2NewDiscreteStates(me, &info) == fmi2OK);
  CHECK(fmi2EnterContinuousTimeMode(me) == fmi2OK);  // fmi2EnterEventMode is called from here only
  auto rhs = [me](const double* y, double* dy) {
    return fmi2SetContinuousStates(me, y, 3) == fmi2OK && fmi2GetDerivatives(me, dy, 3) == fmi2OK
               ? 0
               : -1;
  };
  fmubif::Integrator::Options o;
  o.rtol = 1e-12;
  o.atol = {1e-14, 1e-13, 1e-10};  // 1e-13 times the nominal values 0.1, 1, 1000
  o.max_steps = 1000000;
  fmubif::Integrator cvode(rhs, {}, 0.0, x, o);
  double t = 0.0;
  for (const auto& [duration, speed] : segments) {
    CHECK(fmi2EnterEventMode(me) == fmi2OK);
    set(me, V, speed);
    CHECK(fmi2NewDiscreteStates(me, &info) == fmi2OK);
    CHECK(fmi2EnterContinuousTimeMode(me) == fmi2OK);
    cvode.restart(t, x);
    t += duration;
    cvode.advance(t, x);
  }
  fmi2FreeInstance(me);
  return x;
}

// Largest error over the components, each relative to that component's scale.
double relative_error(const std::vector<double>& got, const std::vector<double>& want,
                      const std::vector<double>& scale) {
  double e = 0;
  for (std::size_t i = 0; i < got.size(); ++i)
    e = std::max(e, std::fabs(got[i] - want[i]) / scale[i]);
  return e;
}

// Linear regime: psi0 = 1e-4 rad keeps the sin/cos terms linear to ~psi0^2 = 1e-8 relative, so
// x(t) = expm(A t) x0 with A the Jacobian at the equilibrium (written out here). fmi2DoStep must
// follow it to 1e-6 of each state's amplitude. The absolute tolerances (tolerance times the
// nominal values) dominate for states a thousandth of their nominal: the error measured is
// ~3e4 times the tolerance (1e-8: 5e-4, 1e-10: 1e-5, 1e-12: 3e-7), hence tolerance 1e-12.
void closed_form_linear_solution() {
  const double k = 2000, c = 7, e = 0.1, Cfa = 2e4, sigma = 0.3, Iz = 1.0, speed = 3.0;
  Eigen::Matrix3d A;
  A << 0, 1, 0, -k / Iz, -c / Iz, -e / Iz, Cfa * speed / sigma, Cfa * e / sigma, -speed / sigma;
  const Eigen::Vector3d x0(1e-4, 0, 0);
  // Eigen's scaling and squaring loses ~1e-8 on A as it is (entries from 1 to 7e4); scaled by
  // the nominal values, D^-1 A D is balanced and expm(A t) = D expm(D^-1 A D t) D^-1 exact.
  const Eigen::DiagonalMatrix<double, 3> D(0.1, 1.0, 1000.0);
  const Eigen::Matrix3d As = D.inverse() * A * D;
  fmi2Component cs = co_simulation({x0[0], x0[1], x0[2]}, speed, 1e-12);
  const int n = 200;
  const double h = 2.0 / n;
  std::vector<Eigen::Vector3d> got, want;
  Eigen::Vector3d amplitude = x0.cwiseAbs();
  for (int i = 1; i <= n; ++i) {
    CHECK(fmi2DoStep(cs, (i - 1) * h, h, fmi2True) == fmi2OK);
    const std::vector<double> x = states(cs);
    got.emplace_back(x[0], x[1], x[2]);
    want.push_back(D * ((As * (i * h)).exp() * (D.inverse() * x0)));
    amplitude = amplitude.cwiseMax(want.back().cwiseAbs());
  }
  double worst = 0;
  for (int i = 0; i < n; ++i)
    worst = std::max(worst, ((got[i] - want[i]).cwiseAbs().cwiseQuotient(amplitude)).maxCoeff());
  std::printf(
      "closed form, linear regime, 2 s in 200 steps: max error %.3g of the amplitude (bound "
      "1e-6)\n",
      worst);
  CHECK(worst < 1e-6);
  fmi2FreeInstance(cs);
}

// Nonlinear amplitude (psi0 = 0.05 rad) against the Model Exchange reference at rtol 1e-12, in
// units of each state's scale (the start yaw, and 1 rad/s, 1000 N: the peaks of the run). At
// tolerance 1e-10: 1e-6. At the default rtol 1e-8: 1e-4, as the global error of 14 periods of
// shimmy is some hundred times the local tolerance.
void against_model_exchange() {
  const std::vector<double> x0{0.05, 0, 0}, scale{0.05, 1.0, 1000.0};
  for (const auto& [tolerance, bound] : {std::pair{1e-10, 1e-6}, std::pair{0.0, 1e-4}}) {
    fmi2Component cs = co_simulation(x0, 3.0, tolerance);
    double worst = 0;
    for (int i = 0; i < 20; ++i) {
      CHECK(fmi2DoStep(cs, 0.1 * i, 0.1, fmi2True) == fmi2OK);
      worst = std::max(
          worst,
          relative_error(states(cs), model_exchange_reference(x0, {{0.1 * (i + 1), 3.0}}), scale));
    }
    std::printf(
        "CS (tolerance %s) vs ME + CVODE rtol 1e-12, 2 s: max error %.3g of scale (bound %g)\n",
        tolerance > 0 ? "1e-10" : "default 1e-8", worst, bound);
    CHECK(worst < bound);
    fmi2FreeInstance(cs);
  }
}

// The integrator alone on a lightly damped oscillator (20 Hz, damping ratio 0.002: a shimmy
// mode near its Hopf point) over 100 periods, with CVODE's difference-quotient Jacobian,
// against the closed form. Stability limit detection (order lowered where BDF 3-5 would be
// unstable for this mode) and Jacobians reused for up to 1000 steps must keep the error of
// CVODE's defaults (3e-5 of x0 at rtol 1e-8: 100 periods of global error; bound 1e-4), and
// the Jacobian must be evaluated less often than by the defaults (every 51 steps), which run
// beside for the counts.
void lightly_damped_oscillator() {
  const double pi = 3.14159265358979323846, w = 2 * pi * 20, zeta = 0.002, x0 = 1e-2;
  const double wd = w * std::sqrt(1 - zeta * zeta);
  auto exact = [&](double t) {
    return x0 * std::exp(-zeta * w * t) * (std::cos(wd * t) + zeta * w / wd * std::sin(wd * t));
  };
  auto rhs = [&](const double* y, double* dy) {
    dy[0] = y[1];
    dy[1] = -w * w * y[0] - 2 * zeta * w * y[1];
    return 0;
  };
  for (const bool tuned : {true, false}) {
    fmubif::Integrator::Options o;
    o.rtol = 1e-8;
    // rtol times nominal values 0.01 and 1, as the wrapper does.
    o.atol = {1e-8 * 1e-2, 1e-8 * 1.0};
    if (!tuned) {
      o.stability_limit_detection = false;
      o.jacobian_reuse_steps = 51;
    }
    fmubif::Integrator cvode(rhs, {}, 0.0, {x0, 0.0}, o);
    std::vector<double> y;
    double worst = 0;
    for (int i = 1; i <= 500; ++i) {
      cvode.advance(0.01 * i, y);
      worst = std::max(worst, std::fabs(y[0] - exact(0.01 * i)) / x0);
    }
    const fmubif::Integrator::Stats s = cvode.stats();
    std::printf(
        "oscillator, 100 periods (%s): max error %.3g of x0; %ld steps, %ld right-hand sides + %ld "
        "in %ld Jacobians, %ld error test failures\n",
        tuned ? "stability limit detection, Jacobian reused" : "CVODE defaults", worst, s.steps,
        s.rhs_evals, s.jacobian_rhs_evals, s.jacobian_evals, s.error_test_failures);
    CHECK(worst < 1e-4);
    if (tuned) CHECK(s.jacobian_evals * 51 < s.steps);
  }
}

// V raised from 3 to 20 m/s at t = 1 s between two steps: the second second follows the new
// speed (reference: Model Exchange with V changed in Event Mode), not the old one. Tolerance
// 1e-11 (the growing shimmy at 20 m/s amplifies the error), bound 1e-6 of scale.
void parameter_change_between_steps() {
  const std::vector<double> x0{0.05, 0, 0}, scale{0.05, 1.0, 1000.0};
  fmi2Component cs = co_simulation(x0, 3.0, 1e-11);
  CHECK(fmi2DoStep(cs, 0.0, 1.0, fmi2True) == fmi2OK);
  set(cs, V, 20.0);  // a tunable parameter between steps: allowed in Co-Simulation
  errors_logged = 0;
  const double negative = -1.0;
  CHECK(fmi2SetReal(cs, &V, 1, &negative) == fmi2Error);  // out of range: refused, 20 kept
  CHECK(errors_logged == 1);
  CHECK(fmi2DoStep(cs, 1.0, 1.0, fmi2True) == fmi2OK);
  const std::vector<double> changed = model_exchange_reference(x0, {{1.0, 3.0}, {1.0, 20.0}});
  const std::vector<double> unchanged = model_exchange_reference(x0, {{2.0, 3.0}});
  const double err = relative_error(states(cs), changed, scale);
  std::printf(
      "V 3 -> 20 m/s at t = 1 s: error %.3g of scale against the reference (bound 1e-6); "
      "the unchanged run differs by %.3g\n",
      err, relative_error(unchanged, changed, scale));
  CHECK(err < 1e-6);
  CHECK(relative_error(unchanged, changed, scale) > 1e-2);
  fmi2FreeInstance(cs);
}

// Save at t = 0.5, go on to 1, restore, redo the step to 1: the same states (CVODE restarts
// from the restored point, so agreement is to the integration tolerance, 1e-10, not bit for bit:
// 1e-7 of scale).
void fmu_state_round_trip() {
  const std::vector<double> scale{0.05, 1.0, 1000.0};
  fmi2Component cs = co_simulation({0.05, 0, 0}, 3.0, 1e-10);
  CHECK(fmi2DoStep(cs, 0.0, 0.5, fmi2False) == fmi2OK);
  fmi2FMUstate saved = nullptr;
  CHECK(fmi2GetFMUstate(cs, &saved) == fmi2OK);
  CHECK(fmi2DoStep(cs, 0.5, 0.5, fmi2False) == fmi2OK);
  const std::vector<double> first = states(cs);
  CHECK(fmi2SetFMUstate(cs, saved) == fmi2OK);
  double t = 0;
  CHECK(fmi2GetRealStatus(cs, fmi2LastSuccessfulTime, &t) == fmi2OK && t == 0.5);
  CHECK(fmi2DoStep(cs, 0.5, 0.5, fmi2False) == fmi2OK);
  const double err = relative_error(states(cs), first, scale);
  std::printf(
      "FMU state restored at t = 0.5, step redone: %.3g of scale from the first run (bound 1e-7)\n",
      err);
  CHECK(err < 1e-7);

  // A Model Exchange snapshot does not fit a Co-Simulation instance.
  fmi2Component me = fmi2Instantiate("me", fmi2ModelExchange, fmubif::model_spec().guid().c_str(),
                                     "", &callbacks, fmi2False, fmi2False);
  fmi2SetupExperiment(me, fmi2False, 0, 0, fmi2False, 0);
  fmi2EnterInitializationMode(me);
  fmi2ExitInitializationMode(me);
  fmi2FMUstate other = nullptr;
  CHECK(fmi2GetFMUstate(me, &other) == fmi2OK);
  CHECK(fmi2SetFMUstate(cs, other) == fmi2Error);
  fmi2FreeFMUstate(me, &other);
  fmi2FreeFMUstate(cs, &saved);
  fmi2FreeInstance(me);
  fmi2FreeInstance(cs);
}

// Negative cubic damping (c3 = -1e6) with psi_dot = 1 rad/s blows up in finite time (~1e-6 s):
// fmi2DoStep fails with CVODE's flag and message, leaves the states and time at the step's
// start, and the instance is in the error state until fmi2Reset.
void failed_integration() {
  fmi2Component cs = fmi2Instantiate("cs", fmi2CoSimulation, fmubif::model_spec().guid().c_str(),
                                     "", &callbacks, fmi2False, fmi2False);
  set(cs, c3, -1e6);
  set(cs, psi_dot, 1.0);
  CHECK(fmi2SetupExperiment(cs, fmi2False, 0, 0, fmi2False, 0) == fmi2OK);
  CHECK(fmi2EnterInitializationMode(cs) == fmi2OK);
  CHECK(fmi2ExitInitializationMode(cs) == fmi2OK);
  errors_logged = 0;
  CHECK(fmi2DoStep(cs, 0.0, 1.0, fmi2False) == fmi2Error);
  CHECK(errors_logged == 1);
  std::printf("failed step logs: %s\n", last_error.c_str());
  CHECK(last_error.find("CVode failed with CV_") != std::string::npos);
  double t = -1;
  CHECK(fmi2GetRealStatus(cs, fmi2LastSuccessfulTime, &t) == fmi2OK && t == 0.0);
  CHECK(states(cs)[1] == 1.0);
  CHECK(fmi2DoStep(cs, 0.0, 1.0, fmi2False) == fmi2Error);  // error state: only reset, free, get
  CHECK(fmi2Reset(cs) == fmi2OK);
  CHECK(fmi2SetupExperiment(cs, fmi2False, 0, 0, fmi2False, 0) == fmi2OK);
  CHECK(fmi2EnterInitializationMode(cs) == fmi2OK);
  CHECK(fmi2ExitInitializationMode(cs) == fmi2OK);
  CHECK(fmi2DoStep(cs, 0.0, 1.0, fmi2False) == fmi2OK);  // start values again: c3 = 0
  fmi2FreeInstance(cs);
}

// Calls the Co-Simulation state machine refuses, each with one logged error.
void mode_rules() {
  const std::string guid = fmubif::model_spec().guid();
  auto refused = [](fmi2Status s) {
    const bool ok = s == fmi2Error && errors_logged == 1;
    errors_logged = 0;
    return ok;
  };
  errors_logged = 0;
  fmi2Component cs =
      fmi2Instantiate("cs", fmi2CoSimulation, guid.c_str(), "", &callbacks, fmi2False, fmi2False);
  CHECK(refused(fmi2DoStep(cs, 0.0, 0.1, fmi2False)));  // before initialisation
  // Tolerance must be > 0.
  CHECK(fmi2SetupExperiment(cs, fmi2True, 0.0, 0.0, fmi2False, 0.0) == fmi2Error);
  errors_logged = 0;
  CHECK(fmi2SetupExperiment(cs, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
  CHECK(fmi2EnterInitializationMode(cs) == fmi2OK);
  CHECK(refused(fmi2DoStep(cs, 0.0, 0.1, fmi2False)));  // in Initialization Mode
  CHECK(fmi2ExitInitializationMode(cs) == fmi2OK);

  // Model Exchange functions are not part of this instance's interface.
  double x[3] = {0, 0, 0};
  fmi2EventInfo info;
  CHECK(refused(fmi2GetDerivatives(cs, x, 3)));
  CHECK(refused(fmi2SetContinuousStates(cs, x, 3)));
  CHECK(refused(fmi2GetContinuousStates(cs, x, 3)));
  CHECK(refused(fmi2EnterEventMode(cs)));
  CHECK(refused(fmi2NewDiscreteStates(cs, &info)));
  CHECK(refused(fmi2SetTime(cs, 1.0)));

  // Between steps: states cannot be set; the step must start where the last one ended.
  CHECK(refused(fmi2SetReal(cs, &psi, 1, x)));
  CHECK(refused(fmi2DoStep(cs, 0.0, 0.0, fmi2False)));
  CHECK(refused(fmi2DoStep(cs, 0.0, -0.1, fmi2False)));
  CHECK(fmi2DoStep(cs, 0.0, 0.1, fmi2False) == fmi2OK);
  CHECK(refused(fmi2DoStep(cs, 0.0, 0.1, fmi2False)));
  // Round-off in the importer's time is accepted.
  CHECK(fmi2DoStep(cs, 0.1 + 1e-15, 0.1, fmi2False) == fmi2OK);

  // What is not supported says so; the status functions that exist answer.
  const fmi2Integer order = 1;
  const double rate = 0;
  fmi2Status status;
  fmi2String text;
  fmi2Integer integer;
  CHECK(refused(fmi2SetRealInputDerivatives(cs, &V, 1, &order, &rate)));
  CHECK(refused(fmi2GetRealOutputDerivatives(cs, &psi, 1, &order, x)));
  CHECK(refused(fmi2CancelStep(cs)));
  CHECK(refused(fmi2GetStatus(cs, fmi2DoStepStatus, &status)));
  CHECK(refused(fmi2GetStringStatus(cs, fmi2PendingStatus, &text)));
  CHECK(refused(fmi2GetIntegerStatus(cs, fmi2DoStepStatus, &integer)));
  double t = 0;
  CHECK(fmi2GetRealStatus(cs, fmi2LastSuccessfulTime, &t) == fmi2OK);
  CHECK_CLOSE(t, 0.2, 1e-14, 0);
  fmi2Boolean terminated = fmi2True;
  CHECK(fmi2GetBooleanStatus(cs, fmi2Terminated, &terminated) == fmi2OK && terminated == fmi2False);

  CHECK(fmi2Terminate(cs) == fmi2OK);
  CHECK(refused(fmi2DoStep(cs, t, 0.1, fmi2False)));  // after termination
  fmi2FreeInstance(cs);

  // And Co-Simulation functions on a Model Exchange instance.
  fmi2Component me =
      fmi2Instantiate("me", fmi2ModelExchange, guid.c_str(), "", &callbacks, fmi2False, fmi2False);
  fmi2SetupExperiment(me, fmi2False, 0, 0, fmi2False, 0);
  fmi2EnterInitializationMode(me);
  fmi2ExitInitializationMode(me);
  CHECK(refused(fmi2DoStep(me, 0.0, 0.1, fmi2False)));
  CHECK(refused(fmi2GetRealStatus(me, fmi2LastSuccessfulTime, &t)));
  fmi2FreeInstance(me);
}

}  // namespace

int main() {
  closed_form_linear_solution();
  against_model_exchange();
  lightly_damped_oscillator();
  parameter_change_between_steps();
  fmu_state_round_trip();
  failed_integration();
  mode_rules();
  return fmubif_test::report("test_fmi2_cosimulation");
}
