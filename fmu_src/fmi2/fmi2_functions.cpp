// The one FMI 2.0 wrapper for every fmubif model, Model Exchange and Co-Simulation from the
// same binary: instance life cycle, the standard's state machines of both interfaces (one
// table, enforced strictly, as vendor FMUs do), get/set by value reference, FMU state
// snapshots and their checked serialization, logging through the importer's callback, and
// fmi2DoStep integrating the model with CVODE. No exception leaves an exported function.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "fmi2/integrator.hpp"
#include "fmi2/model.hpp"
#include "fmi2Functions.h"

namespace {

using fmubif::Causality;
using fmubif::Variability;

// Model Exchange: instantiated -> initialization -> event <-> continuous_time -> terminated.
// Co-Simulation: instantiated -> initialization -> step_complete -> terminated; fmi2DoStep is
// synchronous (stepInProgress is never observable). error is the standard's Error state, after
// a failed fmi2DoStep or an exception inside the FMU: the instance may be half updated, so it
// computes nothing until fmi2Reset or fmi2SetFMUstate. The numbers are written into serialized
// FMU states.
enum class Mode : std::uint32_t {
  instantiated,
  initialization,
  event,
  continuous_time,
  step_complete,
  terminated,
  error
};
constexpr std::uint32_t kModeCount = 7;

using Modes = unsigned;
constexpr Modes bit(Mode m) { return 1u << static_cast<unsigned>(m); }
constexpr Modes I = bit(Mode::instantiated), N = bit(Mode::initialization), E = bit(Mode::event),
                C = bit(Mode::continuous_time), S = bit(Mode::step_complete),
                T = bit(Mode::terminated), X = bit(Mode::error);
constexpr Modes kAnyME = I | N | E | C | T | X, kAnyCS = I | N | S | T | X;

// Where a function may be called: its modes on a Model Exchange and on a Co-Simulation
// instance (0: a function of the other interface only). The tables of FMI 2.0.5 sections 3.2.3
// and 4.2.4; which variables a call may touch in a mode is checked by the call itself. The
// tables allow the getters in Error "for diagnosis only": fmi2GetReal and the state getters
// return what is stored there, the functions that compute (derivatives, event indicators,
// directional derivatives) are left out.
struct Rule {
  const char* function;
  Modes me, cs;
};
constexpr Rule kSetDebugLogging{"fmi2SetDebugLogging", kAnyME, kAnyCS};
constexpr Rule kSetupExperiment{"fmi2SetupExperiment", I, I};
constexpr Rule kEnterInitializationMode{"fmi2EnterInitializationMode", I, I};
constexpr Rule kExitInitializationMode{"fmi2ExitInitializationMode", N, N};
constexpr Rule kTerminate{"fmi2Terminate", E | C, S};
constexpr Rule kReset{"fmi2Reset", kAnyME, kAnyCS};
constexpr Rule kGetReal{"fmi2GetReal", N | E | C | T | X, N | S | T | X};
constexpr Rule kGetInteger{"fmi2GetInteger", N | E | C | T | X, N | S | T | X};
constexpr Rule kGetBoolean{"fmi2GetBoolean", N | E | C | T | X, N | S | T | X};
constexpr Rule kGetString{"fmi2GetString", N | E | C | T | X, N | S | T | X};
constexpr Rule kSetReal{"fmi2SetReal", I | N | E | C, I | N | S};
constexpr Rule kSetInteger{"fmi2SetInteger", I | N | E, I | N | S};
constexpr Rule kSetBoolean{"fmi2SetBoolean", I | N | E, I | N | S};
constexpr Rule kSetString{"fmi2SetString", I | N | E, I | N | S};
constexpr Rule kGetFMUstate{"fmi2GetFMUstate", kAnyME, kAnyCS};
constexpr Rule kSetFMUstate{"fmi2SetFMUstate", kAnyME, kAnyCS};
constexpr Rule kFreeFMUstate{"fmi2FreeFMUstate", kAnyME, kAnyCS};
constexpr Rule kSerializedFMUstateSize{"fmi2SerializedFMUstateSize", kAnyME, kAnyCS};
constexpr Rule kSerializeFMUstate{"fmi2SerializeFMUstate", kAnyME, kAnyCS};
constexpr Rule kDeSerializeFMUstate{"fmi2DeSerializeFMUstate", kAnyME, kAnyCS};
constexpr Rule kGetDirectionalDerivative{"fmi2GetDirectionalDerivative", N | E | C | T, N | S | T};
// Model Exchange only
constexpr Rule kEnterEventMode{"fmi2EnterEventMode", C, 0};
constexpr Rule kNewDiscreteStates{"fmi2NewDiscreteStates", E, 0};
constexpr Rule kEnterContinuousTimeMode{"fmi2EnterContinuousTimeMode", E, 0};
constexpr Rule kCompletedIntegratorStep{"fmi2CompletedIntegratorStep", C, 0};
constexpr Rule kSetTime{"fmi2SetTime", E | C, 0};
constexpr Rule kSetContinuousStates{"fmi2SetContinuousStates", C, 0};
constexpr Rule kGetDerivatives{"fmi2GetDerivatives", N | E | C | T, 0};
constexpr Rule kGetEventIndicators{"fmi2GetEventIndicators", N | E | C | T, 0};
constexpr Rule kGetContinuousStates{"fmi2GetContinuousStates", N | E | C | T | X, 0};
constexpr Rule kGetNominalsOfContinuousStates{"fmi2GetNominalsOfContinuousStates",
                                              I | E | C | T | X, 0};
// Co-Simulation only (stepInProgress, the state of fmi2CancelStep and fmi2GetStatus, never occurs)
constexpr Rule kSetRealInputDerivatives{"fmi2SetRealInputDerivatives", 0, I | N | S};
constexpr Rule kGetRealOutputDerivatives{"fmi2GetRealOutputDerivatives", 0, S | T | X};
constexpr Rule kDoStep{"fmi2DoStep", 0, S};
constexpr Rule kCancelStep{"fmi2CancelStep", 0, kAnyCS};
constexpr Rule kGetStatus{"fmi2GetStatus", 0, S | T | X};
constexpr Rule kGetRealStatus{"fmi2GetRealStatus", 0, S | T | X};
constexpr Rule kGetIntegerStatus{"fmi2GetIntegerStatus", 0, S | T | X};
constexpr Rule kGetBooleanStatus{"fmi2GetBooleanStatus", 0, S | T | X};
constexpr Rule kGetStringStatus{"fmi2GetStringStatus", 0, S | T | X};

// Relative tolerance of fmi2DoStep's CVODE when fmi2SetupExperiment defines none; absolute
// tolerances are this times each state's nominal value (the usual convention of FMU tools).
constexpr double kDefaultRelativeTolerance = 1e-8;

const char* mode_name(Mode m) {
  switch (m) {
    case Mode::instantiated: return "Instantiated";
    case Mode::initialization: return "Initialization Mode";
    case Mode::event: return "Event Mode";
    case Mode::continuous_time: return "Continuous-Time Mode";
    case Mode::step_complete: return "Step Complete (Co-Simulation, initialised)";
    case Mode::terminated: return "Terminated";
    case Mode::error: return "the Error state";
  }
  return "?";
}

std::string mode_list(Modes modes) {
  std::string names;
  for (std::uint32_t m = 0; m < kModeCount; ++m)
    if (modes & bit(static_cast<Mode>(m)))
      names += (names.empty() ? "" : ", ") + std::string(mode_name(static_cast<Mode>(m)));
  return names;
}

bool mode_of_interface(Mode m, fmi2Type type) {
  if (m == Mode::event || m == Mode::continuous_time) return type == fmi2ModelExchange;
  if (m == Mode::step_complete) return type == fmi2CoSimulation;
  return true;
}

// A message to the importer without an instance (fmi2Instantiate); never throws.
void log_without_instance(const fmi2CallbackFunctions* functions, fmi2String instance,
                          const char* message) noexcept {
  if (functions && functions->logger)
    functions->logger(functions->componentEnvironment, instance ? instance : "", fmi2Error,
                      "logStatusError", "%s", message);
}

struct Instance {
  std::string name, guid;
  fmi2Type type = fmi2ModelExchange;
  fmi2CallbackFunctions callbacks{};
  bool logging_on = false;
  Mode mode = Mode::instantiated;
  double time = 0.0;
  bool dirty = true;  // derivatives and outputs must be recomputed before they are read
  std::unique_ptr<fmubif::Model> model;
  std::vector<unsigned> states, derivatives;
  // Co-Simulation: the integrator of fmi2DoStep, created at the first step; restart is set
  // whenever the integrated problem changed (inputs, parameters, FMU state), so that CVODE
  // does not carry a history of the old one.
  double rtol = kDefaultRelativeTolerance;
  std::unique_ptr<fmubif::Integrator> integrator;
  bool restart = true;
  std::string model_failure;  // the model's last failure inside an integration

  const fmubif::Variable& variable(unsigned vr) const { return model->spec().variables[vr]; }
  bool is_state(unsigned vr) const {
    return std::find(states.begin(), states.end(), vr) != states.end();
  }

  void log(fmi2Status status, const char* category, const std::string& message) const {
    if (callbacks.logger && (logging_on || status >= fmi2Error))
      callbacks.logger(callbacks.componentEnvironment, name.c_str(), status, category, "%s",
                       message.c_str());
  }

  fmi2Status error(const std::string& message) const {
    log(fmi2Error, "logStatusError", message);
    return fmi2Error;
  }

  fmi2Status forward(const fmubif::Log& l, bool ok) {
    for (const auto& e : l.events) log(fmi2OK, "logEvents", e);
    if (ok) return fmi2OK;
    std::string all;
    for (const auto& e : l.errors) all += (all.empty() ? "" : "; ") + e;
    return error(all.empty() ? "model evaluation failed" : all);
  }

  // Whether the state machine allows the call now; if not, says why (wrong interface or mode).
  bool permits(const Rule& rule) const {
    const Modes modes = type == fmi2ModelExchange ? rule.me : rule.cs;
    if (modes & bit(mode)) return true;
    if (modes == 0) {
      log(fmi2Error, "logStatusError",
          std::string(rule.function) +
              (rule.me ? " is a Model Exchange function" : " is a Co-Simulation function") +
              "; this instance was instantiated for " +
              (type == fmi2ModelExchange ? "Model Exchange" : "Co-Simulation"));
    } else {
      log(fmi2Error, "logStatusError",
          std::string(rule.function) + " is not allowed in " + mode_name(mode) + " (only in " +
              mode_list(modes) + ")");
    }
    return false;
  }

  // After an exception the instance may be half updated: it enters the Error state. Builds its
  // message without allocating, since the exception may have been std::bad_alloc.
  fmi2Status broken(const char* function, const char* what) noexcept {
    mode = Mode::error;
    dirty = restart = true;
    char message[640];
    std::snprintf(message, sizeof message,
                  "%s: %s; the instance is in the Error state (fmi2Reset, fmi2SetFMUstate or "
                  "fmi2FreeInstance)",
                  function, what);
    if (callbacks.logger)
      callbacks.logger(callbacks.componentEnvironment, name.c_str(), fmi2Error, "logStatusError",
                       "%s", message);
    return fmi2Error;
  }

  fmi2Status ensure_evaluated() {
    if (!dirty) return fmi2OK;
    fmubif::Log l;
    const bool ok = model->evaluate(l);
    if (ok) {
      for (unsigned vr : derivatives) {
        if (!std::isfinite(model->values()[vr]))
          return error("non-finite derivative " + variable(vr).name);
      }
      dirty = false;
    }
    return forward(l, ok);
  }

  // Which variables the standard lets an importer set in the current mode.
  bool settable(unsigned vr, std::string& why) const {
    const fmubif::Variable& v = variable(vr);
    const bool state = is_state(vr);
    const bool before_init_end = mode == Mode::instantiated || mode == Mode::initialization;
    if (v.variability == Variability::constant) {
      why = v.name + " is a constant";
      return false;
    }
    if (v.causality == Causality::input) return true;
    if (v.causality == Causality::parameter) {
      if (before_init_end) return true;
      if (v.variability == Variability::tunable &&
          (mode == Mode::event || mode == Mode::step_complete))
        return true;
      why =
          v.name + (v.variability != Variability::tunable
                        ? " is a fixed parameter: set it before initialisation ends"
                    : type == fmi2ModelExchange ? " is a tunable parameter: set it in Event Mode"
                                                : " is a tunable parameter: set it between steps");
      return false;
    }
    if (state && before_init_end) return true;
    why = v.name + (!state                      ? " is calculated by the model and cannot be set"
                    : type == fmi2ModelExchange ? " is a state: use fmi2SetContinuousStates"
                                                : " is a state: set it before initialisation ends");
    return false;
  }

  // In Initialization Mode only outputs, states and state derivatives may be read (the tables'
  // footnote 2): the values that initialisation computes.
  bool readable(unsigned vr, std::string& why) const {
    const fmubif::Variable& v = variable(vr);
    if (mode != Mode::initialization || v.causality == Causality::output || v.derivative_of >= 0 ||
        is_state(vr))
      return true;
    why = v.name +
          " is no output, state or state derivative, the only variables readable in "
          "Initialization Mode";
    return false;
  }

  // fmi2GetDirectionalDerivative's unknowns: state derivatives and continuous outputs (in
  // Initialization Mode the InitialUnknowns, here the same set); its knowns: states and
  // continuous inputs, in Initialization Mode also the parameters (FMI 2.0.5 section 2.1.9).
  bool differentiable(unsigned vr, bool known, std::string& why) const {
    const fmubif::Variable& v = variable(vr);
    const bool continuous = v.variability == Variability::continuous;
    if (!known) {
      if (v.derivative_of >= 0 || (v.causality == Causality::output && continuous)) return true;
      why = v.name + " is not an unknown (only state derivatives and continuous outputs are)";
      return false;
    }
    if (is_state(vr) || (v.causality == Causality::input && continuous)) return true;
    if (mode == Mode::initialization && v.causality == Causality::parameter) return true;
    why = v.name + (mode == Mode::initialization
                        ? " is not a known (states, inputs and parameters are)"
                        : " is not a known (only states and continuous inputs are)");
    return false;
  }

  double nominal(std::size_t i) const {
    const double n = variable(states[i]).nominal;
    return n > 0 ? n : 1.0;
  }

  void set_states(const double* y) {
    for (std::size_t i = 0; i < states.size(); ++i) model->values()[states[i]] = y[i];
    dirty = true;
  }

  // CVODE's callbacks run inside its C code, which no exception may cross: one becomes an
  // unrecoverable failure of the callback, and its message reaches fmi2DoStep's error.
  template <class F>
  int callback(F&& f) noexcept {
    const char* what = "an exception that is not a std::exception";
    try {
      return f();
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    try {
      model_failure = what;
    } catch (...) {
    }
    return -1;
  }

  // CVODE's right-hand side: a failed evaluation is recoverable, CVODE retries a shorter step.
  int rhs(const double* y, double* ydot) {
    set_states(y);
    fmubif::Log l;
    const bool ok = model->evaluate(l);
    for (const auto& e : l.events) log(fmi2OK, "logEvents", e);
    if (!ok) {
      model_failure.clear();
      for (const auto& e : l.errors) model_failure += (model_failure.empty() ? "" : "; ") + e;
      return 1;
    }
    for (std::size_t i = 0; i < derivatives.size(); ++i) {
      ydot[i] = model->values()[derivatives[i]];
      if (!std::isfinite(ydot[i])) {
        model_failure = "non-finite " + variable(derivatives[i]).name;
        return 1;
      }
    }
    dirty = false;
    return 0;
  }

  // CVODE's Jacobian, column by column from the model's exact directional derivatives.
  int jacobian(const double* y, double* J) {
    set_states(y);
    const double one = 1.0;
    fmubif::Log l;
    for (std::size_t j = 0; j < states.size(); ++j) {
      if (!model->directional_derivative({states[j]}, &one, derivatives, J + j * states.size(),
                                         l)) {
        model_failure = l.errors.empty() ? "directional derivative failed" : l.errors.back();
        return 1;
      }
    }
    return 0;
  }

  // Integrates the states from time to t_end; on failure the states stay at time.
  fmi2Status step(double t_end) {
    if (states.empty()) {  // nothing to integrate, and CVODE cannot take zero equations
      time = t_end;
      dirty = true;
      return fmi2OK;
    }
    std::vector<double> y(states.size());
    for (std::size_t i = 0; i < states.size(); ++i) y[i] = model->values()[states[i]];
    const std::vector<double> start = y;
    model_failure.clear();
    try {
      if (!integrator) {
        fmubif::Integrator::Options o;
        o.rtol = rtol;
        for (std::size_t i = 0; i < states.size(); ++i) o.atol.push_back(rtol * nominal(i));
        fmubif::Integrator::Jacobian jac;
        if (model->spec().provides_directional_derivative)
          jac = [this](const double* x, double* J) {
            return callback([&] { return jacobian(x, J); });
          };
        integrator = std::make_unique<fmubif::Integrator>(
            [this](const double* x, double* dx) { return callback([&] { return rhs(x, dx); }); },
            jac, time, y, o);
      } else if (restart) {
        integrator->restart(time, y);
      }
      restart = false;
      integrator->advance(t_end, y);
    } catch (const std::exception& e) {
      set_states(start.data());
      mode = Mode::error;
      restart = true;
      return error("fmi2DoStep from t = " + std::to_string(time) + " to " + std::to_string(t_end) +
                   ": " + e.what() +
                   (model_failure.empty() ? "" : " (last model failure: " + model_failure + ")"));
    }
    set_states(y.data());
    time = t_end;
    if (logging_on) {
      const fmubif::Integrator::Stats s = integrator->stats();
      log(fmi2OK, "logEvents",
          "fmi2DoStep to t = " + std::to_string(time) + ": " + std::to_string(s.steps) +
              " CVODE steps, " + std::to_string(s.rhs_evals) + " right-hand sides, " +
              std::to_string(s.jacobian_evals) + " Jacobians (" +
              std::to_string(s.jacobian_rhs_evals) + " right-hand sides in them), " +
              std::to_string(s.nonlinear_iterations) + " Newton iterations, " +
              std::to_string(s.nonlinear_failures) + " Newton failures, " +
              std::to_string(s.error_test_failures) + " error test failures, " +
              std::to_string(s.linear_setups) + " linear setups since the last restart; order " +
              std::to_string(s.last_order) + ", step " + std::to_string(s.last_step));
    }
    return fmi2OK;
  }
};

// Every exported function with an instance runs through here: the state machine's rule first,
// then the body. An exception (std::bad_alloc, a throw in model code) never reaches the
// importer: the instance enters the Error state and the call returns fmi2Error with a message.
template <class Body>
fmi2Status call(fmi2Component c, const Rule& rule, Body&& body) noexcept {
  auto* inst = static_cast<Instance*>(c);
  if (!inst) return fmi2Error;  // no instance, no logger to say so
  try {
    return inst->permits(rule) ? body(*inst) : fmi2Error;
  } catch (const std::exception& e) {
    return inst->broken(rule.function, e.what());
  } catch (...) {
    return inst->broken(rule.function, "an exception that is not a std::exception");
  }
}

bool valid_refs(const Instance& inst, const char* function, const fmi2ValueReference vr[],
                size_t n) {
  if (n > 0 && !vr)
    return inst.error(std::string(function) + ": null value reference array"), false;
  const size_t count = inst.model->spec().variables.size();
  for (size_t i = 0; i < n; ++i)
    if (vr[i] >= count)
      return inst.error(std::string(function) + ": unknown value reference " +
                        std::to_string(vr[i])),
             false;
  return true;
}

bool present(const Instance& inst, const char* function, const void* array, size_t n) {
  if (n == 0 || array) return true;
  inst.error(std::string(function) + ": null array for " + std::to_string(n) + " values");
  return false;
}

// An FMU state snapshot: values, time, mode and the model's internal solver memory, tagged
// with the variable table it belongs to.
struct Snapshot {
  const fmubif::ModelSpec* spec = nullptr;
  std::vector<double> values;
  std::vector<double> internal;
  double time = 0.0;
  Mode mode = Mode::instantiated;
};

Snapshot* snapshot_of(const Instance& inst, fmi2FMUstate state, const char* function) {
  auto* snap = static_cast<Snapshot*>(state);
  if (snap && snap->spec == &inst.model->spec() &&
      snap->values.size() == inst.model->values().size())
    return snap;
  inst.error(std::string(function) + ": not an FMU state of this model");
  return nullptr;
}

// Serialized FMU state: this header, the values, the internal state, then an FNV-1a checksum
// of all bytes before it. Native byte order: a state is read back by the binary that wrote it.
struct StateHeader {
  char tag[8];            // kStateTag
  std::uint32_t version;  // kStateVersion
  std::uint32_t mode;     // Mode
  std::uint64_t size;     // bytes of the whole serialization, checksum included
  char guid[40];          // the model's GUID, NUL-padded
  double time;
  std::uint64_t n_values, n_internal;  // doubles that follow
};
constexpr char kStateTag[8] = {'f', 'm', 'u', 'b', 'i', 'f', 'S', 'T'};
constexpr std::uint32_t kStateVersion = 1;
using Checksum = std::uint64_t;

size_t serialized_size(const Snapshot& s) {
  return sizeof(StateHeader) + sizeof(double) * (s.values.size() + s.internal.size()) +
         sizeof(Checksum);
}

void serialize(const Instance& inst, const Snapshot& s, fmi2Byte* bytes) {
  StateHeader h{};
  std::memcpy(h.tag, kStateTag, sizeof h.tag);
  h.version = kStateVersion;
  h.mode = static_cast<std::uint32_t>(s.mode);
  h.size = serialized_size(s);
  std::snprintf(h.guid, sizeof h.guid, "%s", inst.guid.c_str());
  h.time = s.time;
  h.n_values = s.values.size();
  h.n_internal = s.internal.size();
  char* at = bytes;
  std::memcpy(at, &h, sizeof h);
  at += sizeof h;
  std::memcpy(at, s.values.data(), sizeof(double) * s.values.size());
  at += sizeof(double) * s.values.size();
  std::memcpy(at, s.internal.data(), sizeof(double) * s.internal.size());
  at += sizeof(double) * s.internal.size();
  const Checksum sum = fmubif::fnv1a(bytes, static_cast<size_t>(at - bytes));
  std::memcpy(at, &sum, sizeof sum);
}

// The snapshot in `bytes`, if they are a whole, intact state of this model for this instance's
// interface; else false with the reason.
bool deserialize(const Instance& inst, const fmi2Byte* bytes, size_t size, Snapshot& out,
                 std::string& why) {
  StateHeader h;
  if (!bytes || size < sizeof h + sizeof(Checksum))
    return why = std::to_string(size) + " bytes are too few for an fmubif FMU state", false;
  std::memcpy(&h, bytes, sizeof h);
  if (std::memcmp(h.tag, kStateTag, sizeof h.tag) != 0)
    return why = "the bytes are not an fmubif FMU state", false;
  if (h.version != kStateVersion)
    return why = "state format version " + std::to_string(h.version) +
                 ", this binary reads version " + std::to_string(kStateVersion),
           false;
  if (h.size != size)
    return why = "the state has " + std::to_string(h.size) + " bytes, got " + std::to_string(size) +
                 " (truncated or extended)",
           false;
  Checksum sum;
  std::memcpy(&sum, bytes + size - sizeof sum, sizeof sum);
  if (sum != fmubif::fnv1a(bytes, size - sizeof sum))
    return why = "checksum mismatch: the bytes are corrupted", false;
  h.guid[sizeof h.guid - 1] = '\0';
  if (inst.guid != h.guid)
    return why = "a state of another model (GUID " + std::string(h.guid) + ", this is " +
                 inst.guid + ")",
           false;
  const size_t n = inst.model->values().size();
  if (h.n_values != n || h.n_internal > size / sizeof(double) ||
      size != sizeof h + sizeof(double) * (h.n_values + h.n_internal) + sizeof sum)
    return why = "the state holds " + std::to_string(h.n_values) + " values, the model has " +
                 std::to_string(n),
           false;
  if (h.mode >= kModeCount || !mode_of_interface(static_cast<Mode>(h.mode), inst.type))
    return why = "the state's mode (" + std::to_string(h.mode) +
                 ") is not one of this instance's interface",
           false;
  if (!std::isfinite(h.time)) return why = "the state's time is not finite", false;
  out.spec = &inst.model->spec();
  out.mode = static_cast<Mode>(h.mode);
  out.time = h.time;
  const fmi2Byte* at = bytes + sizeof h;
  out.values.resize(h.n_values);
  std::memcpy(out.values.data(), at, sizeof(double) * h.n_values);
  out.internal.resize(h.n_internal);
  std::memcpy(out.internal.data(), at + sizeof(double) * h.n_values, sizeof(double) * h.n_internal);
  return true;
}

fmi2Status no_variables(Instance& inst, size_t nvr, const char* kind) {
  return nvr == 0 ? fmi2OK : inst.error(std::string("this model has no ") + kind + " variables");
}

}  // namespace

extern "C" {

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t, const fmi2String[]) {
  return call(c, kSetDebugLogging, [&](Instance& inst) {
    inst.logging_on = loggingOn != fmi2False;
    return fmi2OK;
  });
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String, const fmi2CallbackFunctions* functions, fmi2Boolean,
                              fmi2Boolean loggingOn) {
  try {
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
      log_without_instance(
          functions, instanceName,
          ("fmi2Instantiate: unknown fmuType " + std::to_string(static_cast<int>(fmuType)))
              .c_str());
      return nullptr;
    }
    const fmubif::ModelSpec& spec = fmubif::model_spec();
    const std::string guid = spec.guid();
    if (!fmuGUID || guid != fmuGUID) {
      log_without_instance(functions, instanceName,
                           ("GUID mismatch: binary has " + guid + ", importer passed " +
                            (fmuGUID ? fmuGUID : "(null)"))
                               .c_str());
      return nullptr;
    }
    auto inst = std::make_unique<Instance>();
    inst->name = instanceName ? instanceName : spec.model_identifier;
    inst->guid = guid;
    inst->type = fmuType;
    if (functions) inst->callbacks = *functions;
    inst->logging_on = loggingOn != fmi2False;
    inst->model = fmubif::create_model();
    inst->states = spec.states();
    inst->derivatives = spec.derivatives();
    return inst.release();
  } catch (const std::exception& e) {
    char message[600];
    std::snprintf(message, sizeof message, "fmi2Instantiate: %s", e.what());
    log_without_instance(functions, instanceName, message);
  } catch (...) {
    log_without_instance(functions, instanceName,
                         "fmi2Instantiate: an exception that is not a std::exception");
  }
  return nullptr;
}

// Destructors do not throw (one that did would end the process whatever caught it).
void fmi2FreeInstance(fmi2Component c) { delete static_cast<Instance*>(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean, fmi2Real) {
  return call(c, kSetupExperiment, [&](Instance& inst) {
    // The tolerance is fmi2DoStep's; a Model Exchange importer integrates with its own.
    if (toleranceDefined && inst.type == fmi2CoSimulation) {
      if (!(tolerance > 0 && tolerance < 1))
        return inst.error("fmi2SetupExperiment: tolerance = " + std::to_string(tolerance) +
                          " is not in (0, 1)");
      inst.rtol = tolerance;
    }
    inst.time = startTime;
    return fmi2OK;
  });
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  return call(c, kEnterInitializationMode, [&](Instance& inst) {
    inst.mode = Mode::initialization;
    inst.dirty = true;
    return fmi2OK;
  });
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  return call(c, kExitInitializationMode, [&](Instance& inst) {
    fmubif::Log l;
    const bool ok = inst.model->check_values(l);
    const fmi2Status s = inst.forward(l, ok);
    if (s != fmi2OK) return s;
    inst.mode = inst.type == fmi2CoSimulation ? Mode::step_complete : Mode::event;
    return inst.ensure_evaluated();
  });
}

fmi2Status fmi2Terminate(fmi2Component c) {
  return call(c, kTerminate, [&](Instance& inst) {
    inst.mode = Mode::terminated;
    return fmi2OK;
  });
}

fmi2Status fmi2Reset(fmi2Component c) {
  return call(c, kReset, [&](Instance& inst) {
    inst.model->reset_to_start();
    inst.model->set_internal_state({});
    inst.mode = Mode::instantiated;
    inst.time = 0.0;
    inst.dirty = true;
    inst.rtol = kDefaultRelativeTolerance;
    inst.integrator.reset();  // rebuilt at the next fmi2DoStep, with the tolerance then set
    return fmi2OK;
  });
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
  return call(c, kGetReal, [&](Instance& inst) {
    if (!valid_refs(inst, "fmi2GetReal", vr, nvr) || !present(inst, "fmi2GetReal", value, nvr))
      return fmi2Error;
    std::string why;
    bool calculated = false;
    for (size_t i = 0; i < nvr; ++i) {
      if (!inst.readable(vr[i], why)) return inst.error("fmi2GetReal: " + why);
      calculated = calculated || !inst.variable(vr[i]).has_start;
    }
    fmi2Status s = fmi2OK;
    if (inst.mode == Mode::error && calculated) {
      inst.log(
          fmi2Warning, "logStatusError",
          "fmi2GetReal in the Error state: the values stored before the error, for diagnosis only");
      s = fmi2Warning;
    } else if (calculated) {
      s = inst.ensure_evaluated();
      if (s != fmi2OK) return s;
    }
    for (size_t i = 0; i < nvr; ++i) value[i] = inst.model->values()[vr[i]];
    return s;
  });
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
  return call(c, kSetReal, [&](Instance& inst) {
    if (!valid_refs(inst, "fmi2SetReal", vr, nvr) || !present(inst, "fmi2SetReal", value, nvr))
      return fmi2Error;
    std::string why;
    for (size_t i = 0; i < nvr; ++i)
      if (!inst.settable(vr[i], why))
        return inst.error("fmi2SetReal in " + std::string(mode_name(inst.mode)) + ": " + why);
    std::vector<double>& values = inst.model->values();
    const std::vector<double> before = values;
    for (size_t i = 0; i < nvr; ++i) values[vr[i]] = value[i];
    inst.dirty = true;
    // Inputs and tunable parameters set after initialisation are checked at once; a rejected
    // call leaves every value as it was.
    if (inst.mode == Mode::event || inst.mode == Mode::continuous_time ||
        inst.mode == Mode::step_complete) {
      fmubif::Log l;
      const bool ok = inst.model->check_values(l);
      if (!ok) values = before;
      else if (values != before) inst.restart = true;
      return inst.forward(l, ok);
    }
    return fmi2OK;
  });
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference[], size_t nvr, fmi2Integer[]) {
  return call(c, kGetInteger, [&](Instance& inst) { return no_variables(inst, nvr, "Integer"); });
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference[], size_t nvr, fmi2Boolean[]) {
  return call(c, kGetBoolean, [&](Instance& inst) { return no_variables(inst, nvr, "Boolean"); });
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference[], size_t nvr, fmi2String[]) {
  return call(c, kGetString, [&](Instance& inst) { return no_variables(inst, nvr, "String"); });
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference[], size_t nvr,
                          const fmi2Integer[]) {
  return call(c, kSetInteger, [&](Instance& inst) { return no_variables(inst, nvr, "Integer"); });
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference[], size_t nvr,
                          const fmi2Boolean[]) {
  return call(c, kSetBoolean, [&](Instance& inst) { return no_variables(inst, nvr, "Boolean"); });
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference[], size_t nvr,
                         const fmi2String[]) {
  return call(c, kSetString, [&](Instance& inst) { return no_variables(inst, nvr, "String"); });
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) {
  return call(c, kGetFMUstate, [&](Instance& inst) {
    if (!state) return inst.error("fmi2GetFMUstate: null FMUstate pointer");
    // A non-null *state is one this FMU returned before: it is overwritten.
    Snapshot* snap = *state ? snapshot_of(inst, *state, "fmi2GetFMUstate") : nullptr;
    if (*state && !snap) return fmi2Error;
    std::unique_ptr<Snapshot> fresh = snap ? nullptr : std::make_unique<Snapshot>();
    Snapshot& s = snap ? *snap : *fresh;
    s.spec = &inst.model->spec();
    s.values = inst.model->values();
    s.internal = inst.model->internal_state();
    s.time = inst.time;
    s.mode = inst.mode;
    if (fresh) *state = fresh.release();
    return fmi2OK;
  });
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
  return call(c, kSetFMUstate, [&](Instance& inst) {
    const Snapshot* snap = snapshot_of(inst, state, "fmi2SetFMUstate");
    if (!snap) return fmi2Error;
    if (!mode_of_interface(snap->mode, inst.type))
      return inst.error(
          "fmi2SetFMUstate: the state was saved by an instance of the other interface");
    inst.model->values() = snap->values;
    inst.model->set_internal_state(snap->internal);
    inst.time = snap->time;
    inst.mode = snap->mode;
    inst.dirty = true;
    inst.restart = true;
    return fmi2OK;
  });
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {
  return call(c, kFreeFMUstate, [&](Instance&) {
    if (state) {
      delete static_cast<Snapshot*>(*state);
      *state = nullptr;
    }
    return fmi2OK;
  });
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size) {
  return call(c, kSerializedFMUstateSize, [&](Instance& inst) {
    const Snapshot* snap = snapshot_of(inst, state, "fmi2SerializedFMUstateSize");
    if (!snap || !size)
      return snap ? inst.error("fmi2SerializedFMUstateSize: null size pointer") : fmi2Error;
    *size = serialized_size(*snap);
    return fmi2OK;
  });
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
  return call(c, kSerializeFMUstate, [&](Instance& inst) {
    const Snapshot* snap = snapshot_of(inst, state, "fmi2SerializeFMUstate");
    if (!snap) return fmi2Error;
    if (!bytes || size < serialized_size(*snap))
      return inst.error("fmi2SerializeFMUstate: the buffer has " + std::to_string(size) +
                        " bytes, the state needs " + std::to_string(serialized_size(*snap)));
    serialize(inst, *snap, bytes);
    return fmi2OK;
  });
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate* state) {
  return call(c, kDeSerializeFMUstate, [&](Instance& inst) {
    if (!state) return inst.error("fmi2DeSerializeFMUstate: null FMUstate pointer");
    // As in fmi2GetFMUstate, a non-null *state is an earlier one to reuse; bytes that are not a
    // state of this instance leave it untouched.
    Snapshot* reuse = *state ? snapshot_of(inst, *state, "fmi2DeSerializeFMUstate") : nullptr;
    if (*state && !reuse) return fmi2Error;
    auto snap = std::make_unique<Snapshot>();
    std::string why;
    if (!deserialize(inst, bytes, size, *snap, why))
      return inst.error("fmi2DeSerializeFMUstate: " + why);
    if (reuse) *reuse = std::move(*snap);
    else *state = snap.release();
    return fmi2OK;
  });
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
  return call(c, kGetDirectionalDerivative, [&](Instance& inst) {
    const char* fn = "fmi2GetDirectionalDerivative";
    if (!inst.model->spec().provides_directional_derivative)
      return inst.error(std::string(fn) + ": not provided by this model");
    if (!valid_refs(inst, fn, vUnknown_ref, nUnknown) ||
        !valid_refs(inst, fn, vKnown_ref, nKnown) || !present(inst, fn, dvKnown, nKnown) ||
        !present(inst, fn, dvUnknown, nUnknown))
      return fmi2Error;
    std::string why;
    for (size_t i = 0; i < nUnknown; ++i)
      if (!inst.differentiable(vUnknown_ref[i], false, why))
        return inst.error(std::string(fn) + " in " + mode_name(inst.mode) + ": " + why);
    for (size_t i = 0; i < nKnown; ++i)
      if (!inst.differentiable(vKnown_ref[i], true, why))
        return inst.error(std::string(fn) + " in " + mode_name(inst.mode) + ": " + why);
    const std::vector<unsigned> known(vKnown_ref, vKnown_ref + nKnown);
    const std::vector<unsigned> unknown(vUnknown_ref, vUnknown_ref + nUnknown);
    fmubif::Log l;
    const bool ok = inst.model->directional_derivative(known, dvKnown, unknown, dvUnknown, l);
    return inst.forward(l, ok);
  });
}

fmi2Status fmi2EnterEventMode(fmi2Component c) {
  return call(c, kEnterEventMode, [&](Instance& inst) {
    inst.mode = Mode::event;
    return fmi2OK;
  });
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* info) {
  return call(c, kNewDiscreteStates, [&](Instance& inst) {
    if (!info) return inst.error("fmi2NewDiscreteStates: null eventInfo");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
  });
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
  return call(c, kEnterContinuousTimeMode, [&](Instance& inst) {
    inst.mode = Mode::continuous_time;
    return fmi2OK;
  });
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean, fmi2Boolean* enterEventMode,
                                       fmi2Boolean* terminateSimulation) {
  return call(c, kCompletedIntegratorStep, [&](Instance& inst) {
    if (!enterEventMode || !terminateSimulation)
      return inst.error("fmi2CompletedIntegratorStep: null argument");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
  });
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
  return call(c, kSetTime, [&](Instance& inst) {
    inst.time = time;
    inst.dirty = true;
    return fmi2OK;
  });
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
  return call(c, kSetContinuousStates, [&](Instance& inst) {
    if (nx != inst.states.size())
      return inst.error("fmi2SetContinuousStates: got " + std::to_string(nx) +
                        " states, model has " + std::to_string(inst.states.size()));
    if (!present(inst, "fmi2SetContinuousStates", x, nx)) return fmi2Error;
    for (size_t i = 0; i < nx; ++i)
      if (!std::isfinite(x[i]))
        return inst.error("fmi2SetContinuousStates: " + inst.variable(inst.states[i]).name +
                          " is not finite");
    inst.set_states(x);
    return fmi2OK;
  });
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
  return call(c, kGetDerivatives, [&](Instance& inst) {
    if (nx != inst.derivatives.size())
      return inst.error("fmi2GetDerivatives: wrong number of states");
    if (!present(inst, "fmi2GetDerivatives", dx, nx)) return fmi2Error;
    const fmi2Status s = inst.ensure_evaluated();
    if (s != fmi2OK) return s;
    for (size_t i = 0; i < nx; ++i) dx[i] = inst.model->values()[inst.derivatives[i]];
    return fmi2OK;
  });
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real[], size_t ni) {
  return call(c, kGetEventIndicators, [&](Instance& inst) {
    return ni == 0 ? fmi2OK : inst.error("this model has no event indicators");
  });
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
  return call(c, kGetContinuousStates, [&](Instance& inst) {
    if (nx != inst.states.size())
      return inst.error("fmi2GetContinuousStates: wrong number of states");
    if (!present(inst, "fmi2GetContinuousStates", x, nx)) return fmi2Error;
    for (size_t i = 0; i < nx; ++i) x[i] = inst.model->values()[inst.states[i]];
    return fmi2OK;
  });
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
  return call(c, kGetNominalsOfContinuousStates, [&](Instance& inst) {
    if (nx != inst.states.size())
      return inst.error("fmi2GetNominalsOfContinuousStates: wrong number of states");
    if (!present(inst, "fmi2GetNominalsOfContinuousStates", x_nominal, nx)) return fmi2Error;
    for (size_t i = 0; i < nx; ++i) x_nominal[i] = inst.nominal(i);
    return fmi2OK;
  });
}

// ---- Co-Simulation ---------------------------------------------------------------------------
// Inputs are held constant over a communication step (canInterpolateInputs="false",
// maxOutputDerivativeOrder="0"), and fmi2DoStep returns only once the step is done
// (canRunAsynchronuously="false"), so there is never a pending step to query or cancel.

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t,
                                       const fmi2Integer[], const fmi2Real[]) {
  return call(c, kSetRealInputDerivatives, [&](Instance& inst) {
    return inst.error(
        "fmi2SetRealInputDerivatives is not supported (canInterpolateInputs=\"false\"): "
        "inputs are held constant over a communication step");
  });
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t,
                                        const fmi2Integer[], fmi2Real[]) {
  return call(c, kGetRealOutputDerivatives, [&](Instance& inst) {
    return inst.error(
        "fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder=\"0\")");
  });
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean) {
  return call(c, kDoStep, [&](Instance& inst) {
    if (!(communicationStepSize > 0))
      return inst.error("fmi2DoStep: communicationStepSize = " +
                        std::to_string(communicationStepSize) + " must be positive");
    // The importer's running sum of step sizes may differ from ours by round-off.
    if (std::fabs(currentCommunicationPoint - inst.time) >
        1e-10 * std::max(1.0, std::fabs(inst.time))) {
      char buf[160];
      std::snprintf(buf, sizeof buf,
                    "fmi2DoStep: currentCommunicationPoint = %.17g is not the time reached by the "
                    "last step, %.17g",
                    currentCommunicationPoint, inst.time);
      return inst.error(buf);
    }
    return inst.step(currentCommunicationPoint + communicationStepSize);
  });
}

fmi2Status fmi2CancelStep(fmi2Component c) {
  return call(c, kCancelStep, [&](Instance& inst) {
    return inst.error(
        "fmi2CancelStep: fmi2DoStep is synchronous, there is no step in progress to cancel");
  });
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind, fmi2Status*) {
  return call(c, kGetStatus, [&](Instance& inst) {
    return inst.error(
        "fmi2GetStatus: fmi2DoStep never returns fmi2Pending, there is no step status to query");
  });
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
  return call(c, kGetRealStatus, [&](Instance& inst) {
    if (s != fmi2LastSuccessfulTime)
      return inst.error("fmi2GetRealStatus: only fmi2LastSuccessfulTime is a Real status");
    if (!value) return inst.error("fmi2GetRealStatus: null value pointer");
    *value = inst.time;  // a failed step leaves the time where the step started
    return fmi2OK;
  });
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind, fmi2Integer*) {
  return call(c, kGetIntegerStatus, [&](Instance& inst) {
    return inst.error("fmi2GetIntegerStatus: FMI 2.0 defines no Integer status");
  });
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
  return call(c, kGetBooleanStatus, [&](Instance& inst) {
    if (s != fmi2Terminated)
      return inst.error("fmi2GetBooleanStatus: only fmi2Terminated is a Boolean status");
    if (!value) return inst.error("fmi2GetBooleanStatus: null value pointer");
    *value = fmi2False;  // the models never ask to end the simulation
    return fmi2OK;
  });
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind, fmi2String*) {
  return call(c, kGetStringStatus, [&](Instance& inst) {
    return inst.error(
        "fmi2GetStringStatus: fmi2DoStep never returns fmi2Pending, there is no pending status");
  });
}

}  // extern "C"
