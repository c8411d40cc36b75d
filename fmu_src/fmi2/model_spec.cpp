#include "fmi2/model_spec.hpp"

#include <cstdint>
#include <cstdio>
#include <set>
#include <sstream>

namespace fmubif {
namespace {

const char* causality_name(Causality c) {
  switch (c) {
    case Causality::parameter: return "parameter";
    case Causality::input: return "input";
    case Causality::output: return "output";
    case Causality::local: return "local";
  }
  return "local";
}

const char* variability_name(Variability v) {
  switch (v) {
    case Variability::constant: return "constant";
    case Variability::fixed: return "fixed";
    case Variability::tunable: return "tunable";
    case Variability::continuous: return "continuous";
  }
  return "continuous";
}

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char ch : s) {
    switch (ch) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += ch;
    }
  }
  return out;
}

std::string real_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// A ModelStructure list of Unknowns; omitted when empty, since the schema wants at least one
// Unknown in each list present (a model without states has no <Derivatives>).
void unknowns(std::ostringstream& x, const char* tag, const std::vector<unsigned>& vrs) {
  if (vrs.empty()) return;
  x << "    <" << tag << ">\n";
  for (unsigned vr : vrs) x << "      <Unknown index=\"" << vr + 1 << "\"/>\n";
  x << "    </" << tag << ">\n";
}

}  // namespace

std::vector<unsigned> ModelSpec::states() const {
  std::vector<unsigned> out;
  for (const auto& v : variables)
    if (v.derivative_of >= 0) out.push_back(static_cast<unsigned>(v.derivative_of));
  return out;
}

std::vector<unsigned> ModelSpec::derivatives() const {
  std::vector<unsigned> out;
  for (unsigned vr = 0; vr < variables.size(); ++vr)
    if (variables[vr].derivative_of >= 0) out.push_back(vr);
  return out;
}

std::vector<unsigned> ModelSpec::outputs() const {
  std::vector<unsigned> out;
  for (unsigned vr = 0; vr < variables.size(); ++vr)
    if (variables[vr].causality == Causality::output) out.push_back(vr);
  return out;
}

std::uint64_t fnv1a(const void* data, std::size_t size, std::uint64_t h) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < size; ++i) {
    h ^= bytes[i];
    h *= 1099511628211ULL;
  }
  return h;
}

std::string ModelSpec::guid() const {
  // Two 64-bit passes (the second seeded by the first) fill the GUID's 128 bits.
  const std::string text = description_with_guid("");
  const std::uint64_t a = fnv1a(text.data(), text.size());
  const std::uint64_t b = fnv1a(text.data(), text.size(), a ^ 0x9e3779b97f4a7c15ULL);
  char buf[40];
  std::snprintf(buf, sizeof buf, "{%08x-%04x-%04x-%04x-%012llx}", static_cast<unsigned>(a >> 32),
                static_cast<unsigned>((a >> 16) & 0xffff), static_cast<unsigned>(a & 0xffff),
                static_cast<unsigned>(b >> 48),
                static_cast<unsigned long long>(b & 0xffffffffffffULL));
  return buf;
}

std::string ModelSpec::model_description_xml() const { return description_with_guid(guid()); }

std::string ModelSpec::description_with_guid(const std::string& guid) const {
  std::ostringstream x;
  x << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"" << xml_escape(model_name)
    << "\" guid=\"" << guid << "\" description=\"" << xml_escape(description)
    << "\" generationTool=\"fmubif\" variableNamingConvention=\"structured\""
    << " numberOfEventIndicators=\"0\">\n"
    << "  <ModelExchange modelIdentifier=\"" << model_identifier
    << "\" completedIntegratorStepNotNeeded=\"true\" canNotUseMemoryManagementFunctions=\"true\""
    << " canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\""
    << " providesDirectionalDerivative=\"" << (provides_directional_derivative ? "true" : "false")
    << "\"/>\n"
    // The same binary integrates itself with CVODE in fmi2DoStep (fmi2_functions.cpp).
    << "  <CoSimulation modelIdentifier=\"" << model_identifier
    << "\" canHandleVariableCommunicationStepSize=\"true\""
    << " canNotUseMemoryManagementFunctions=\"true\""
    << " canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\""
    << " providesDirectionalDerivative=\"" << (provides_directional_derivative ? "true" : "false")
    << "\"/>\n";

  std::set<std::string> units;
  for (const auto& v : variables)
    if (!v.unit.empty()) units.insert(v.unit);
  if (!units.empty()) {
    x << "  <UnitDefinitions>\n";
    for (const auto& u : units) x << "    <Unit name=\"" << xml_escape(u) << "\"/>\n";
    x << "  </UnitDefinitions>\n";
  }
  x << "  <LogCategories>\n"
    << "    <Category name=\"logEvents\" description=\"mode changes and parameter updates\"/>\n"
    << "    <Category name=\"logStatusError\" description=\"failed solves and rejected calls\"/>\n"
    << "  </LogCategories>\n"
    << "  <DefaultExperiment startTime=\"0\" stopTime=\"" << real_text(stop_time) << "\"/>\n"
    << "  <ModelVariables>\n";

  // FMI indices are 1-based positions in ModelVariables; here position == value reference.
  for (unsigned vr = 0; vr < variables.size(); ++vr) {
    const Variable& v = variables[vr];
    x << "    <ScalarVariable name=\"" << xml_escape(v.name) << "\" valueReference=\"" << vr
      << "\" causality=\"" << causality_name(v.causality) << "\" variability=\""
      << variability_name(v.variability) << "\"";
    if (v.causality == Causality::output || v.causality == Causality::local) {
      if (v.variability != Variability::constant)
        x << " initial=\"" << (v.has_start ? "exact" : "calculated") << "\"";
    }
    if (!v.description.empty()) x << " description=\"" << xml_escape(v.description) << "\"";
    x << ">\n      <Real";
    if (v.has_start) x << " start=\"" << real_text(v.start) << "\"";
    if (!v.unit.empty()) x << " unit=\"" << xml_escape(v.unit) << "\"";
    if (v.derivative_of >= 0) x << " derivative=\"" << v.derivative_of + 1 << "\"";
    if (v.nominal > 0) x << " nominal=\"" << real_text(v.nominal) << "\"";
    if (v.min > -1e300) x << " min=\"" << real_text(v.min) << "\"";
    if (v.max < 1e300) x << " max=\"" << real_text(v.max) << "\"";
    x << "/>\n    </ScalarVariable>\n";
  }
  x << "  </ModelVariables>\n  <ModelStructure>\n";

  unknowns(x, "Outputs", outputs());
  unknowns(x, "Derivatives", derivatives());
  std::vector<unsigned> initial;
  for (unsigned vr = 0; vr < variables.size(); ++vr) {
    const Variable& v = variables[vr];
    const bool calculated_output = v.causality == Causality::output && !v.has_start;
    if (calculated_output || v.derivative_of >= 0) initial.push_back(vr);
  }
  unknowns(x, "InitialUnknowns", initial);
  x << "  </ModelStructure>\n</fmiModelDescription>\n";
  return x.str();
}

Variable parameter(std::string name, double start, std::string unit, std::string description,
                   Variability variability, double min, double max) {
  Variable v{std::move(name), Causality::parameter,  variability, start, true,
             std::move(unit), std::move(description)};
  v.min = min;
  v.max = max;
  return v;
}

Variable input(std::string name, double start, std::string unit, std::string description,
               double min, double max) {
  Variable v{std::move(name), Causality::input,      Variability::continuous, start, true,
             std::move(unit), std::move(description)};
  v.min = min;
  v.max = max;
  return v;
}

Variable state(std::string name, double start, std::string unit, std::string description,
               double nominal) {
  Variable v{std::move(name), Causality::local,      Variability::continuous, start, true,
             std::move(unit), std::move(description)};
  v.nominal = nominal;
  return v;
}

Variable derivative(std::string name, unsigned state_vr, std::string unit) {
  Variable v{
      std::move(name), Causality::local, Variability::continuous, 0.0, false, std::move(unit), ""};
  v.derivative_of = static_cast<int>(state_vr);
  return v;
}

Variable output(std::string name, std::string unit, std::string description) {
  return Variable{std::move(name), Causality::output, Variability::continuous, 0.0,
                  false,           std::move(unit),   std::move(description)};
}

Variable diagnostic(std::string name, std::string unit, std::string description) {
  return Variable{std::move(name), Causality::local, Variability::continuous, 0.0,
                  false,           std::move(unit),  std::move(description)};
}

Variable constant_output(std::string name, double value, std::string description) {
  return Variable{std::move(name),       Causality::output, Variability::constant, value, true, "",
                  std::move(description)};
}

}  // namespace fmubif
