// The single table of a model's variables. The FMI wrapper serves values by it and the
// model-description writer turns it into modelDescription.xml, so the two cannot disagree.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace fmubif {

enum class Causality { parameter, input, output, local };
enum class Variability { constant, fixed, tunable, continuous };

struct Variable {
  std::string name;
  Causality causality = Causality::local;
  Variability variability = Variability::continuous;
  double start = 0.0;
  bool has_start = true;  // false for calculated quantities (derivatives, outputs, diagnostics)
  std::string unit;
  std::string description;
  int derivative_of = -1;            // value reference of the state whose derivative this is
  double nominal = 0.0;              // 0: none given
  double min = -1e300, max = 1e300;  // physical range; out of range is fmi2Error
};

struct ModelSpec {
  std::string model_name;
  std::string model_identifier;
  std::string description;
  std::vector<Variable> variables;  // position in the table == value reference
  bool provides_directional_derivative = false;
  double stop_time = 10.0;

  // Value references of the continuous states, in the order of fmi2GetContinuousStates.
  std::vector<unsigned> states() const;
  // Value references of the state derivatives, in the same order as states().
  std::vector<unsigned> derivatives() const;
  std::vector<unsigned> outputs() const;
  // A hash of the whole model description but its guid attribute: any change of the table
  // (names, start values, ranges, units, descriptions, capabilities) gives another GUID.
  std::string guid() const;
  std::string model_description_xml() const;

 private:
  std::string description_with_guid(const std::string& guid) const;
};

// FNV-1a, 64 bit (stable across compilers, unlike std::hash): the GUID's hash, and the
// checksum of a serialized FMU state.
constexpr std::uint64_t kFnvBasis = 14695981039346656037ULL;
std::uint64_t fnv1a(const void* data, std::size_t size, std::uint64_t h = kFnvBasis);

// Table-building helpers keep model files short and readable.
Variable parameter(std::string name, double start, std::string unit, std::string description,
                   Variability variability = Variability::tunable, double min = -1e300,
                   double max = 1e300);
Variable input(std::string name, double start, std::string unit, std::string description,
               double min = -1e300, double max = 1e300);
Variable state(std::string name, double start, std::string unit, std::string description,
               double nominal = 1.0);
Variable derivative(std::string name, unsigned state_vr, std::string unit);
Variable output(std::string name, std::string unit, std::string description);
// A calculated local (causality local, initial calculated): what a model reports about itself
// (a solver's residual or iteration count) that is no function of states and inputs, and so
// no output with directional derivatives; fmi2GetReal reads it by name.
Variable diagnostic(std::string name, std::string unit, std::string description);
Variable constant_output(std::string name, double value, std::string description);

}  // namespace fmubif
