// What a model provides to the FMI wrapper. A model is its variable table plus an evaluation
// that fills derivatives and outputs from states, inputs and parameters; all FMI bookkeeping
// (modes, logging, state snapshots) lives once in fmi2_functions.cpp.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <unsupported/Eigen/AutoDiff>

#include "fmi2/model_spec.hpp"

namespace fmubif {

// Collects the messages of one call; the wrapper forwards them to the importer's logger.
struct Log {
  std::vector<std::string> errors;
  std::vector<std::string> events;
  bool fail(std::string message) {
    errors.push_back(std::move(message));
    return false;
  }
};

class Model {
 public:
  explicit Model(const ModelSpec& spec);
  virtual ~Model() = default;

  const ModelSpec& spec() const { return spec_; }
  std::vector<double>& values() { return values_; }
  const std::vector<double>& values() const { return values_; }
  void reset_to_start();

  // Fill derivatives and outputs at the current values. false (with a message in log) on failure.
  virtual bool evaluate(Log& log) = 0;
  // d(unknown)/d(known) * seed at the current values. The wrapper passes only what the
  // standard allows in the current mode: unknowns are derivatives and continuous outputs,
  // knowns states and inputs (in Initialization Mode parameters too).
  virtual bool directional_derivative(const std::vector<unsigned>& known, const double* seed,
                                      const std::vector<unsigned>& unknown, double* out, Log& log);
  // Physical checks of parameters and inputs beyond their min/max (e.g. |V| > 0).
  virtual bool check_values(Log& log) const;
  // Internal solver memory (warm starts) saved with an FMU state; none by default.
  virtual std::vector<double> internal_state() const { return {}; }
  virtual void set_internal_state(const std::vector<double>&) {}

 protected:
  const ModelSpec& spec_;
  std::vector<double> values_;
};

// A model whose equations are one function template over the scalar type, evaluated with
// double for values and with forward-mode dual numbers for exact directional derivatives.
// Equations::eval<T>(std::vector<T>& v) reads states/inputs/parameters from v (indexed by value
// reference) and writes derivatives and outputs into it.
template <class Equations>
class EquationModel : public Model {
 public:
  using Model::Model;
  using Dual = Eigen::AutoDiffScalar<Eigen::Matrix<double, 1, 1>>;

  bool evaluate(Log& log) override { return Equations::eval(values_, log); }

  bool directional_derivative(const std::vector<unsigned>& known, const double* seed,
                              const std::vector<unsigned>& unknown, double* out,
                              Log& log) override {
    dual_.resize(values_.size());
    for (std::size_t i = 0; i < values_.size(); ++i)
      dual_[i] = Dual(values_[i], Eigen::Matrix<double, 1, 1>::Zero());
    for (std::size_t k = 0; k < known.size(); ++k) dual_[known[k]].derivatives()(0) += seed[k];
    if (!Equations::eval(dual_, log)) return false;
    for (std::size_t k = 0; k < unknown.size(); ++k) out[k] = dual_[unknown[k]].derivatives()(0);
    return true;
  }

 private:
  std::vector<Dual> dual_;
};

// The Jacobian of a model at one point, for models that compute it for all their knowns at once
// (an mbs model: System::solve_tangents with one lane per state and input) while FMI 2.0 asks
// one direction per fmi2GetDirectionalDerivative call. The key is the whole value vector, so any
// change of a state, input or parameter invalidates it.
class JacobianCache {
 public:
  bool valid(const std::vector<double>& values) const { return valid_ && values == key_; }
  void clear() { valid_ = false; }
  // J(i, j) = d values[unknowns[i]] / d values[knowns[j]] at `values`.
  void store(const std::vector<double>& values, std::vector<unsigned> knowns,
             std::vector<unsigned> unknowns, Eigen::MatrixXd J) {
    key_ = values;
    knowns_ = std::move(knowns);
    unknowns_ = std::move(unknowns);
    J_ = std::move(J);
    valid_ = true;
  }
  // out = J(unknown, known) seed; false, with the first reference not among the cached ones
  // in `missing`, if there is one.
  bool apply(const std::vector<unsigned>& known, const double* seed,
             const std::vector<unsigned>& unknown, double* out, unsigned& missing) const {
    for (unsigned vr : known)
      if (index(knowns_, vr) < 0) return missing = vr, false;
    for (std::size_t i = 0; i < unknown.size(); ++i) {
      const int r = index(unknowns_, unknown[i]);
      if (r < 0) return missing = unknown[i], false;
      out[i] = 0.0;
      for (std::size_t k = 0; k < known.size(); ++k)
        out[i] += J_(r, index(knowns_, known[k])) * seed[k];
    }
    return true;
  }

 private:
  static int index(const std::vector<unsigned>& v, unsigned vr) {
    for (std::size_t i = 0; i < v.size(); ++i)
      if (v[i] == vr) return static_cast<int>(i);
    return -1;
  }
  bool valid_ = false;
  std::vector<double> key_;
  std::vector<unsigned> knowns_, unknowns_;
  Eigen::MatrixXd J_;
};

// Each model library defines these two, by FMUBIF_DEFINE_MODEL.
const ModelSpec& model_spec();
std::unique_ptr<Model> create_model();

}  // namespace fmubif

// In namespace fmubif of a model library: model_spec() is the table that `make_spec` builds on
// first use, and create_model() a new instance of the class (the rest of the arguments) over it.
#define FMUBIF_DEFINE_MODEL(make_spec, ...)    \
  const ModelSpec& model_spec() {              \
    static const ModelSpec spec = make_spec(); \
    return spec;                               \
  }                                            \
  std::unique_ptr<Model> create_model() { return std::make_unique<__VA_ARGS__>(model_spec()); }
