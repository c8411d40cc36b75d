// The state machines of FMI 2.0.5 (the tables of sections 3.2.3, Model Exchange, and 4.2.4,
// Co-Simulation), call by call, on the TrailingWheel model: every exported function in every
// mode an instance reaches, each time on a fresh instance brought to that mode. A call must be
// refused by the state machine (fmi2Error, the log naming the mode or the interface) exactly
// where the standard's table has no cross, and a refused call must leave the instance in its
// mode. The expectations below are the standard's tables, written out independently of the
// wrapper's. Then the rules within a mode: which variables fmi2GetReal reads in Initialization
// Mode (a calculated value is computed there, never a placeholder) and fmi2SetReal sets.
#include <cstdarg>
#include <cstdio>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include "check.hpp"
#include "fmi2/model.hpp"
#include "fmi2Functions.h"

namespace {

std::string log_text;

void logger(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String message, ...) {
  char buf[1024];
  va_list args;
  va_start(args, message);
  std::vsnprintf(buf, sizeof buf, message, args);
  va_end(args);
  log_text += buf;
  log_text += '\n';
}
fmi2CallbackFunctions callbacks{logger, nullptr, nullptr, nullptr, nullptr};

unsigned vr_of(const char* name) {
  const auto& vars = fmubif::model_spec().variables;
  for (unsigned i = 0; i < vars.size(); ++i)
    if (vars[i].name == name) return i;
  return ~0u;
}
const unsigned psi = vr_of("psi"), psi_dot = vr_of("psi_dot"), der_psi = vr_of("der(psi)"),
               V = vr_of("V"), c3 = vr_of("c3"), Mz = vr_of("Mz");

enum Mode { Inst, Init, Event, Cont, Step, Term, Err };
const char* const kModeNames[] = {
    "Instantiated",  "Initialization Mode", "Event Mode", "Continuous-Time Mode",
    "Step Complete", "Terminated",          "Error"};
using Modes = std::set<Mode>;

void set(fmi2Component c, unsigned vr, double value) { fmi2SetReal(c, &vr, 1, &value); }

// A fresh instance of `type` in `mode`. The Co-Simulation Error state comes from a failed step:
// negative cubic damping at psi_dot = 1 rad/s blows up within microseconds.
fmi2Component in_mode(fmi2Type type, Mode mode) {
  fmi2Component c = fmi2Instantiate("modes", type, fmubif::model_spec().guid().c_str(), "",
                                    &callbacks, fmi2False, fmi2False);
  CHECK(c != nullptr);
  if (mode == Err) set(c, c3, -1e6), set(c, psi_dot, 1.0);
  if (mode == Inst) return c;
  CHECK(fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0) == fmi2OK);
  CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
  if (mode == Init) return c;
  CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
  if (mode == Event || mode == Step) return c;
  if (mode == Err) {
    CHECK(fmi2DoStep(c, 0.0, 1.0, fmi2False) == fmi2Error);
    return c;
  }
  if (type == fmi2ModelExchange) {
    fmi2EventInfo info;
    CHECK(fmi2NewDiscreteStates(c, &info) == fmi2OK);
    CHECK(fmi2EnterContinuousTimeMode(c) == fmi2OK);
  }
  if (mode == Term) CHECK(fmi2Terminate(c) == fmi2OK);
  return c;
}

bool refused_by_state_machine(fmi2Status s) {
  return s == fmi2Error &&
         (log_text.find(" is not allowed in ") != std::string::npos ||
          log_text.find(" function; this instance was instantiated for ") != std::string::npos);
}

// Whether the instance is still in `mode`: calls that tell the modes apart.
bool still_in(fmi2Component c, fmi2Type type, Mode mode) {
  double x[3], t;
  fmi2Boolean b1, b2;
  fmi2EventInfo info;
  const double seed = 1.0;
  double out;
  switch (mode) {
    case Inst: return fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0) == fmi2OK;
    case Init: return fmi2ExitInitializationMode(c) == fmi2OK;
    case Event: return fmi2NewDiscreteStates(c, &info) == fmi2OK;
    case Cont: return fmi2CompletedIntegratorStep(c, fmi2True, &b1, &b2) == fmi2OK;
    case Step: return fmi2DoStep(c, 0.0, 0.01, fmi2True) == fmi2OK;
    case Term:
      return fmi2Terminate(c) == fmi2Error &&
             fmi2GetDirectionalDerivative(c, &der_psi, 1, &psi, 1, &seed, &out) == fmi2OK &&
             (type == fmi2CoSimulation || fmi2GetContinuousStates(c, x, 3) == fmi2OK);
    case Err:
      return fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t) == fmi2OK &&
             fmi2GetDirectionalDerivative(c, &der_psi, 1, &psi, 1, &seed, &out) == fmi2Error;
  }
  return false;
}

struct Call {
  const char* name;
  std::function<fmi2Status(fmi2Component)> call;
  Modes me, cs;           // where the standard allows it; empty: not of that interface
  bool supported = true;  // false: allowed, but answered with an error (not provided)
};

// fmi2GetFMUstate, then `use` on the state, then fmi2FreeFMUstate.
fmi2Status with_state(fmi2Component c, const std::function<fmi2Status(fmi2FMUstate)>& use) {
  fmi2FMUstate s = nullptr;
  if (fmi2GetFMUstate(c, &s) != fmi2OK) return fmi2Fatal;  // allowed in every mode reached here
  const fmi2Status status = use(s);
  fmi2FreeFMUstate(c, &s);
  return status;
}

std::vector<Call> calls() {
  const Modes all_me{Inst, Init, Event, Cont, Term, Err}, all_cs{Inst, Init, Step, Term, Err};
  const Modes get_me{Init, Event, Cont, Term, Err}, get_cs{Init, Step, Term, Err};
  static double x[3], t;
  static fmi2Boolean b1, b2;
  static fmi2EventInfo info;
  static const double seed = 1.0;
  static const fmi2Integer order = 1;
  static fmi2Status status;
  static fmi2Integer integer;
  static fmi2String text;
  static std::vector<fmi2Byte> bytes;
  return {
      {"fmi2SetDebugLogging",
       [](fmi2Component c) { return fmi2SetDebugLogging(c, fmi2False, 0, nullptr); }, all_me,
       all_cs},
      {"fmi2SetupExperiment",
       [](fmi2Component c) { return fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0); },
       {Inst},
       {Inst}},
      {"fmi2EnterInitializationMode", fmi2EnterInitializationMode, {Inst}, {Inst}},
      {"fmi2ExitInitializationMode", fmi2ExitInitializationMode, {Init}, {Init}},
      {"fmi2Terminate", fmi2Terminate, {Event, Cont}, {Step}},
      {"fmi2Reset", fmi2Reset, all_me, all_cs},
      {"fmi2GetReal", [](fmi2Component c) { return fmi2GetReal(c, &psi, 1, x); }, get_me, get_cs},
      {"fmi2GetInteger", [](fmi2Component c) { return fmi2GetInteger(c, nullptr, 0, nullptr); },
       get_me, get_cs},
      {"fmi2GetBoolean", [](fmi2Component c) { return fmi2GetBoolean(c, nullptr, 0, nullptr); },
       get_me, get_cs},
      {"fmi2GetString", [](fmi2Component c) { return fmi2GetString(c, nullptr, 0, nullptr); },
       get_me, get_cs},
      {"fmi2SetReal",
       [](fmi2Component c) { return fmi2SetReal(c, nullptr, 0, nullptr); },
       {Inst, Init, Event, Cont},
       {Inst, Init, Step}},
      {"fmi2SetInteger",
       [](fmi2Component c) { return fmi2SetInteger(c, nullptr, 0, nullptr); },
       {Inst, Init, Event},
       {Inst, Init, Step}},
      {"fmi2SetBoolean",
       [](fmi2Component c) { return fmi2SetBoolean(c, nullptr, 0, nullptr); },
       {Inst, Init, Event},
       {Inst, Init, Step}},
      {"fmi2SetString",
       [](fmi2Component c) { return fmi2SetString(c, nullptr, 0, nullptr); },
       {Inst, Init, Event},
       {Inst, Init, Step}},
      {"fmi2GetFMUstate",
       [](fmi2Component c) { return with_state(c, [](fmi2FMUstate) { return fmi2OK; }); }, all_me,
       all_cs},
      {"fmi2SetFMUstate",
       [](fmi2Component c) {
         return with_state(c, [c](fmi2FMUstate s) { return fmi2SetFMUstate(c, s); });
       },
       all_me, all_cs},
      {"fmi2FreeFMUstate",
       [](fmi2Component c) {
         fmi2FMUstate s = nullptr;
         fmi2GetFMUstate(c, &s);
         return fmi2FreeFMUstate(c, &s);
       },
       all_me, all_cs},
      {"fmi2SerializedFMUstateSize",
       [](fmi2Component c) {
         return with_state(c, [c](fmi2FMUstate s) {
           size_t n;
           return fmi2SerializedFMUstateSize(c, s, &n);
         });
       },
       all_me, all_cs},
      {"fmi2SerializeFMUstate",
       [](fmi2Component c) {
         return with_state(c, [c](fmi2FMUstate s) {
           bytes.assign(4096, 0);
           return fmi2SerializeFMUstate(c, s, bytes.data(), bytes.size());
         });
       },
       all_me, all_cs},
      {"fmi2DeSerializeFMUstate",
       [](fmi2Component c) {
         size_t n = 0;
         if (with_state(c, [&](fmi2FMUstate s) {
               fmi2SerializedFMUstateSize(c, s, &n);
               bytes.assign(n, 0);
               return fmi2SerializeFMUstate(c, s, bytes.data(), n);
             }) != fmi2OK)
           return fmi2Fatal;
         fmi2FMUstate back = nullptr;
         const fmi2Status s = fmi2DeSerializeFMUstate(c, bytes.data(), n, &back);
         fmi2FreeFMUstate(c, &back);
         return s;
       },
       all_me, all_cs},
      // The Error state allows getters for diagnosis; fmubif computes nothing there.
      {"fmi2GetDirectionalDerivative",
       [](fmi2Component c) {
         return fmi2GetDirectionalDerivative(c, &der_psi, 1, &psi, 1, &seed, x);
       },
       {Init, Event, Cont, Term},
       {Init, Step, Term}},
      // Model Exchange
      {"fmi2EnterEventMode", fmi2EnterEventMode, {Cont}, {}},
      {"fmi2NewDiscreteStates",
       [](fmi2Component c) { return fmi2NewDiscreteStates(c, &info); },
       {Event},
       {}},
      {"fmi2EnterContinuousTimeMode", fmi2EnterContinuousTimeMode, {Event}, {}},
      {"fmi2CompletedIntegratorStep",
       [](fmi2Component c) { return fmi2CompletedIntegratorStep(c, fmi2True, &b1, &b2); },
       {Cont},
       {}},
      {"fmi2SetTime", [](fmi2Component c) { return fmi2SetTime(c, 0.0); }, {Event, Cont}, {}},
      {"fmi2SetContinuousStates",
       [](fmi2Component c) {
         const double y[3] = {0.01, 0.0, 0.0};
         return fmi2SetContinuousStates(c, y, 3);
       },
       {Cont},
       {}},
      {"fmi2GetDerivatives",
       [](fmi2Component c) { return fmi2GetDerivatives(c, x, 3); },
       {Init, Event, Cont, Term},
       {}},
      {"fmi2GetEventIndicators",
       [](fmi2Component c) { return fmi2GetEventIndicators(c, nullptr, 0); },
       {Init, Event, Cont, Term},
       {}},
      {"fmi2GetContinuousStates",
       [](fmi2Component c) { return fmi2GetContinuousStates(c, x, 3); },
       get_me,
       {}},
      {"fmi2GetNominalsOfContinuousStates",
       [](fmi2Component c) { return fmi2GetNominalsOfContinuousStates(c, x, 3); },
       {Inst, Event, Cont, Term, Err},
       {}},
      // Co-Simulation (stepInProgress never occurs: fmi2DoStep is synchronous)
      {"fmi2SetRealInputDerivatives",
       [](fmi2Component c) { return fmi2SetRealInputDerivatives(c, &V, 1, &order, &seed); },
       {},
       {Inst, Init, Step},
       false},
      {"fmi2GetRealOutputDerivatives",
       [](fmi2Component c) { return fmi2GetRealOutputDerivatives(c, &psi, 1, &order, x); },
       {},
       {Step, Term, Err},
       false},
      {"fmi2DoStep",
       [](fmi2Component c) { return fmi2DoStep(c, 0.0, 0.01, fmi2True); },
       {},
       {Step}},
      {"fmi2CancelStep", fmi2CancelStep, {}, all_cs, false},
      {"fmi2GetStatus",
       [](fmi2Component c) { return fmi2GetStatus(c, fmi2DoStepStatus, &status); },
       {},
       {Step, Term, Err},
       false},
      {"fmi2GetRealStatus",
       [](fmi2Component c) { return fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t); },
       {},
       {Step, Term, Err}},
      {"fmi2GetIntegerStatus",
       [](fmi2Component c) { return fmi2GetIntegerStatus(c, fmi2DoStepStatus, &integer); },
       {},
       {Step, Term, Err},
       false},
      {"fmi2GetBooleanStatus",
       [](fmi2Component c) { return fmi2GetBooleanStatus(c, fmi2Terminated, &b1); },
       {},
       {Step, Term, Err}},
      {"fmi2GetStringStatus",
       [](fmi2Component c) { return fmi2GetStringStatus(c, fmi2PendingStatus, &text); },
       {},
       {Step, Term, Err},
       false},
  };
}

// Every call in every reachable mode of one interface. The Model Exchange Error state needs an
// exception inside the FMU (tests/test_fmu_promises.py, with the Thrower fixture).
void table(fmi2Type type, const std::vector<Mode>& modes) {
  int checked = 0;
  for (const Call& call : calls()) {
    const Modes& allowed = type == fmi2ModelExchange ? call.me : call.cs;
    for (Mode mode : modes) {
      fmi2Component c = in_mode(type, mode);
      log_text.clear();
      const fmi2Status s = call.call(c);
      const bool expected = allowed.count(mode) > 0;
      const bool refused = refused_by_state_machine(s);
      if (refused == expected || (expected && call.supported && s == fmi2Error)) {
        std::printf("%s in %s (%s): status %d, expected %s; log: %s", call.name, kModeNames[mode],
                    type == fmi2ModelExchange ? "ME" : "CS", s, expected ? "allowed" : "refused",
                    log_text.c_str());
        CHECK(false);
      }
      if (refused && !still_in(c, type, mode)) {
        std::printf("%s refused in %s left that mode\n", call.name, kModeNames[mode]);
        CHECK(false);
      }
      fmi2FreeInstance(c);
      ++checked;
    }
  }
  std::printf("%s: %d calls checked against the standard's table\n",
              type == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation", checked);
}

// fmi2GetReal before initialisation is refused (a calculated value does not exist yet, no
// placeholder 0); in Initialization Mode outputs, states and derivatives are read, and the
// calculated ones are computed from the start values.
void reading() {
  fmi2Component c = in_mode(fmi2ModelExchange, Inst);
  double value = 123.0;
  log_text.clear();
  CHECK(fmi2GetReal(c, &Mz, 1, &value) == fmi2Error && value == 123.0);
  CHECK(log_text.find("not allowed in Instantiated") != std::string::npos);
  fmi2FreeInstance(c);
  c = in_mode(fmi2ModelExchange, Init);
  const unsigned Fy = vr_of("Fy");
  set(c, Fy, 200.0);  // Mz = -e Fy = -20 N m
  CHECK(fmi2GetReal(c, &Mz, 1, &value) == fmi2OK);
  CHECK_CLOSE(value, -0.1 * 200.0, 1e-15, 0);
  CHECK(fmi2GetReal(c, &der_psi, 1, &value) == fmi2OK && value == 0.0);  // der(psi) = psi_dot = 0
  CHECK(fmi2GetReal(c, &psi, 1, &value) == fmi2OK && value == 0.05);
  log_text.clear();
  // A parameter: not among the Initialization Mode's readable.
  CHECK(fmi2GetReal(c, &V, 1, &value) == fmi2Error);
  CHECK(log_text.find("readable in Initialization Mode") != std::string::npos);
  fmi2FreeInstance(c);
}

// fmi2SetReal by kind of variable and mode (footnotes of the tables): states before the end of
// initialisation, tunable parameters also in Event Mode, calculated values never.
void setting() {
  struct Case {
    unsigned vr;
    Mode mode;
    bool ok;
  };
  const Case cases[] = {{psi, Inst, true},  {psi, Init, true},  {psi, Event, false},
                        {psi, Cont, false}, {V, Inst, true},    {V, Init, true},
                        {V, Event, true},   {V, Cont, false},   {Mz, Inst, false},
                        {Mz, Init, false},  {Mz, Event, false}, {der_psi, Cont, false}};
  for (const Case& k : cases) {
    fmi2Component c = in_mode(fmi2ModelExchange, k.mode);
    const double value = 0.5;
    const fmi2Status s = fmi2SetReal(c, &k.vr, 1, &value);
    if ((s == fmi2OK) != k.ok) {
      std::printf("fmi2SetReal of %s in %s: status %d\n",
                  fmubif::model_spec().variables[k.vr].name.c_str(), kModeNames[k.mode], s);
      CHECK(false);
    }
    fmi2FreeInstance(c);
  }
}

}  // namespace

int main() {
  table(fmi2ModelExchange, {Inst, Init, Event, Cont, Term});
  table(fmi2CoSimulation, {Inst, Init, Step, Term, Err});
  reading();
  setting();
  return fmubif_test::report("test_fmi2_modes");
}
