// The FMI 2.0 wrapper on the TrailingWheel model, called through its C API as an importer
// would: mode rules, derivatives against the closed-form equations, directional derivatives of
// derivatives and outputs against central differences, FMU state round trip, the GUID.
#include <cmath>
#include <cstdarg>
#include <string>
#include <vector>

#include "check.hpp"
#include "fmi2/model.hpp"
#include "fmi2Functions.h"

namespace {

int errors_logged = 0;

void logger(fmi2ComponentEnvironment, fmi2String, fmi2Status status, fmi2String, fmi2String, ...) {
  if (status >= fmi2Error) ++errors_logged;
}

unsigned vr_of(const char* name) {
  const auto& vars = fmubif::model_spec().variables;
  for (unsigned i = 0; i < vars.size(); ++i)
    if (vars[i].name == name) return i;
  return ~0u;
}

}  // namespace

int main() {
  const fmubif::ModelSpec& spec = fmubif::model_spec();
  fmi2CallbackFunctions cb{logger, nullptr, nullptr, nullptr, nullptr};
  fmi2Component c =
      fmi2Instantiate("t", fmi2ModelExchange, spec.guid().c_str(), "", &cb, fmi2False, fmi2False);
  CHECK(c != nullptr);
  CHECK(fmi2Instantiate("t", fmi2ModelExchange, "{wrong}", "", &cb, fmi2False, fmi2False) ==
        nullptr);

  const fmi2ValueReference V = vr_of("V");
  double v = 12.0;
  CHECK(fmi2SetReal(c, &V, 1, &v) == fmi2OK);  // parameters may be set before initialisation
  CHECK(fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0) == fmi2OK);
  CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
  CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
  CHECK(fmi2EnterContinuousTimeMode(c) == fmi2OK);

  // A tunable parameter in Continuous-Time Mode is refused; in Event Mode it is accepted.
  errors_logged = 0;
  v = 20.0;
  CHECK(fmi2SetReal(c, &V, 1, &v) == fmi2Error);
  CHECK(errors_logged == 1);
  CHECK(fmi2EnterEventMode(c) == fmi2OK);
  CHECK(fmi2SetReal(c, &V, 1, &v) == fmi2OK);
  fmi2EventInfo info;
  CHECK(fmi2NewDiscreteStates(c, &info) == fmi2OK);
  CHECK(fmi2EnterContinuousTimeMode(c) == fmi2OK);
  // Out-of-range values are rejected with a message.
  double negative = -1.0;
  const fmi2ValueReference Iz = vr_of("Iz");
  CHECK(fmi2EnterEventMode(c) == fmi2OK);
  CHECK(fmi2SetReal(c, &Iz, 1, &negative) == fmi2Error);
  double kept = 0.0;
  CHECK(fmi2GetReal(c, &Iz, 1, &kept) == fmi2OK && kept == 1.0);  // the rejected value is not kept
  CHECK(fmi2EnterContinuousTimeMode(c) == fmi2OK);

  // Derivatives against the equations written out here independently.
  const double x[3] = {0.1, -0.7, 350.0};
  CHECK(fmi2SetContinuousStates(c, x, 3) == fmi2OK);
  double dx[3];
  CHECK(fmi2GetDerivatives(c, dx, 3) == fmi2OK);
  const double k = 2000, cc = 7, e = 0.1, Cfa = 2e4, sigma = 0.3, I = 1.0, speed = 20.0;
  CHECK_CLOSE(dx[0], x[1], 1e-15, 0);
  CHECK_CLOSE(dx[1], (-k * x[0] - cc * x[1] - e * x[2]) / I, 1e-14, 0);
  CHECK_CLOSE(dx[2],
              (Cfa * (speed * std::sin(x[0]) + e * x[1]) - speed * std::cos(x[0]) * x[2]) / sigma,
              1e-14, 0);

  // Directional derivatives: every column of d(der)/d(states, V input-like) against
  // central differences.
  const auto states = spec.states();
  const auto ders = spec.derivatives();
  for (unsigned j = 0; j < 3; ++j) {
    const double seed = 1.0;
    double col[3];
    CHECK(fmi2GetDirectionalDerivative(c, ders.data(), 3, &states[j], 1, &seed, col) == fmi2OK);
    const double h = 1e-6 * (1.0 + std::fabs(x[j]));
    double xp[3] = {x[0], x[1], x[2]}, xm[3] = {x[0], x[1], x[2]}, fp[3], fm[3];
    xp[j] += h;
    xm[j] -= h;
    fmi2SetContinuousStates(c, xp, 3);
    fmi2GetDerivatives(c, fp, 3);
    fmi2SetContinuousStates(c, xm, 3);
    fmi2GetDerivatives(c, fm, 3);
    for (unsigned i = 0; i < 3; ++i) CHECK_CLOSE(col[i], (fp[i] - fm[i]) / (2 * h), 1e-6, 1e-6);
    fmi2SetContinuousStates(c, x, 3);
  }
  // The output Mz = -e Fy is an unknown too: its row against central differences of fmi2GetReal.
  const fmi2ValueReference Mz = vr_of("Mz");
  for (unsigned j = 0; j < 3; ++j) {
    const double seed = 1.0, h = 1e-6 * (1.0 + std::fabs(x[j]));
    double row, yp, ym;
    CHECK(fmi2GetDirectionalDerivative(c, &Mz, 1, &states[j], 1, &seed, &row) == fmi2OK);
    double xp[3] = {x[0], x[1], x[2]}, xm[3] = {x[0], x[1], x[2]};
    xp[j] += h;
    xm[j] -= h;
    fmi2SetContinuousStates(c, xp, 3);
    fmi2GetReal(c, &Mz, 1, &yp);
    fmi2SetContinuousStates(c, xm, 3);
    fmi2GetReal(c, &Mz, 1, &ym);
    CHECK_CLOSE(row, (yp - ym) / (2 * h), 1e-8, 1e-8);
    fmi2SetContinuousStates(c, x, 3);
  }
  // Outside the standard's sets: a state is no unknown, a parameter no known after initialisation.
  {
    const double seed = 1.0;
    double out;
    errors_logged = 0;
    CHECK(fmi2GetDirectionalDerivative(c, &states[0], 1, &states[1], 1, &seed, &out) == fmi2Error);
    CHECK(fmi2GetDirectionalDerivative(c, &ders[0], 1, &V, 1, &seed, &out) == fmi2Error);
    CHECK(errors_logged == 2);
  }

  // FMU state: save, change, restore, serialise round trip.
  fmi2FMUstate s = nullptr;
  CHECK(fmi2GetFMUstate(c, &s) == fmi2OK);
  const double y[3] = {0, 0, 0};
  fmi2SetContinuousStates(c, y, 3);
  CHECK(fmi2SetFMUstate(c, s) == fmi2OK);
  double back[3];
  fmi2GetContinuousStates(c, back, 3);
  CHECK(back[0] == x[0] && back[1] == x[1] && back[2] == x[2]);
  size_t size = 0;
  CHECK(fmi2SerializedFMUstateSize(c, s, &size) == fmi2OK);
  std::vector<fmi2Byte> bytes(size);
  CHECK(fmi2SerializeFMUstate(c, s, bytes.data(), size) == fmi2OK);
  fmi2FMUstate s2 = nullptr;
  CHECK(fmi2DeSerializeFMUstate(c, bytes.data(), size, &s2) == fmi2OK);
  CHECK(fmi2SetFMUstate(c, s2) == fmi2OK);
  fmi2FreeFMUstate(c, &s);
  fmi2FreeFMUstate(c, &s2);

  // Non-finite states are refused.
  const double bad[3] = {NAN, 0, 0};
  CHECK(fmi2SetContinuousStates(c, bad, 3) == fmi2Error);
  fmi2FreeInstance(c);

  // The GUID hashes the whole model description: any change of the table gives another one.
  const std::string guid = spec.guid();
  CHECK(spec.model_description_xml().find("guid=\"" + guid + "\"") != std::string::npos);
  auto changed = [&](auto edit) {
    fmubif::ModelSpec other = spec;
    edit(other);
    return other.guid() != guid;
  };
  CHECK(!changed([](fmubif::ModelSpec&) {}));
  CHECK(changed([](fmubif::ModelSpec& o) { o.variables[vr_of("k")].start = 2001.0; }));
  CHECK(changed([](fmubif::ModelSpec& o) { o.variables[vr_of("Iz")].min = 1e-6; }));
  CHECK(changed([](fmubif::ModelSpec& o) { o.variables[vr_of("psi")].nominal = 0.2; }));
  CHECK(changed([](fmubif::ModelSpec& o) { o.variables[vr_of("Mz")].description += "."; }));
  CHECK(changed([](fmubif::ModelSpec& o) { o.provides_directional_derivative = false; }));
  CHECK(changed([](fmubif::ModelSpec& o) { o.stop_time = 6.0; }));
  return fmubif_test::report("test_fmi2_wrapper");
}
