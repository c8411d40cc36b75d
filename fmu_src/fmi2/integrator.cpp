#include "fmi2/integrator.hpp"

#include <cstdlib>
#include <type_traits>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

namespace fmubif {
namespace {

struct ContextDeleter {
  void operator()(SUNContext c) const { SUNContext_Free(&c); }
};
struct VectorDeleter {
  void operator()(_generic_N_Vector* v) const { N_VDestroy(v); }
};
struct MatrixDeleter {
  void operator()(_generic_SUNMatrix* m) const { SUNMatDestroy(m); }
};
struct SolverDeleter {
  void operator()(_generic_SUNLinearSolver* s) const { SUNLinSolFree(s); }
};
struct CvodeDeleter {
  void operator()(void* m) const { CVodeFree(&m); }
};

// SUNDIALS constructors report failure by returning NULL.
template <class T>
T* made(T* p, const char* what) {
  if (!p) throw IntegratorError(std::string(what) + " returned NULL (out of memory?)");
  return p;
}

}  // namespace

struct Integrator::Impl {
  Rhs rhs;
  Jacobian jacobian;
  std::string last_message;  // CVODE's most recent error message, from its error handler
  // Declared in creation order and so destroyed in reverse: solver memory first, context last.
  std::unique_ptr<std::remove_pointer_t<SUNContext>, ContextDeleter> ctx;
  std::unique_ptr<_generic_N_Vector, VectorDeleter> y, atol;
  std::unique_ptr<_generic_SUNMatrix, MatrixDeleter> A;
  std::unique_ptr<_generic_SUNLinearSolver, SolverDeleter> LS;
  std::unique_ptr<void, CvodeDeleter> mem;

  // The one check of SUNDIALS return flags (negative: failure), naming the call, the flag and
  // CVODE's explanation.
  void check(int flag, const char* what) {
    if (flag >= 0) return;
    const std::unique_ptr<char, decltype(&std::free)> name(CVodeGetReturnFlagName(flag),
                                                           &std::free);
    std::string message = std::string(what) + " failed with " + (name ? name.get() : "?") + " (" +
                          std::to_string(flag) + ")";
    if (!last_message.empty()) message += ": " + last_message;
    last_message.clear();
    throw IntegratorError(message);
  }

  void load(const std::vector<double>& v) {
    double* d = N_VGetArrayPointer(y.get());
    for (std::size_t i = 0; i < v.size(); ++i) d[i] = v[i];
  }

  static int rhs_fn(realtype, N_Vector y, N_Vector ydot, void* data) {
    return static_cast<Impl*>(data)->rhs(N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
  }
  static int jacobian_fn(realtype, N_Vector y, N_Vector, SUNMatrix J, void* data, N_Vector,
                         N_Vector, N_Vector) {
    return static_cast<Impl*>(data)->jacobian(N_VGetArrayPointer(y), SUNDenseMatrix_Data(J));
  }
  static void error_fn(int code, const char*, const char* function, char* msg, void* data) {
    if (code < 0) static_cast<Impl*>(data)->last_message = std::string(function) + ": " + msg;
  }
};

Integrator::Integrator(Rhs rhs, Jacobian jacobian, double t0, const std::vector<double>& y0,
                       const Options& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.rhs = std::move(rhs);
  m.jacobian = std::move(jacobian);
  const auto n = static_cast<sunindextype>(y0.size());
  if (options.atol.size() != y0.size())
    throw IntegratorError("Integrator: one absolute tolerance per state needed");
  SUNContext ctx = nullptr;
  m.check(SUNContext_Create(nullptr, &ctx), "SUNContext_Create");
  m.ctx.reset(ctx);
  m.y.reset(made(N_VNew_Serial(n, ctx), "N_VNew_Serial"));
  m.atol.reset(made(N_VNew_Serial(n, ctx), "N_VNew_Serial"));
  m.load(y0);
  for (sunindextype i = 0; i < n; ++i) N_VGetArrayPointer(m.atol.get())[i] = options.atol[i];
  m.mem.reset(made(CVodeCreate(CV_BDF, ctx), "CVodeCreate"));
  // First, so that errors of the calls below are captured instead of printed to stderr.
  m.check(CVodeSetErrHandlerFn(m.mem.get(), &Impl::error_fn, &m), "CVodeSetErrHandlerFn");
  m.check(CVodeInit(m.mem.get(), &Impl::rhs_fn, t0, m.y.get()), "CVodeInit");
  m.check(CVodeSetUserData(m.mem.get(), &m), "CVodeSetUserData");
  m.check(CVodeSVtolerances(m.mem.get(), options.rtol, m.atol.get()), "CVodeSVtolerances");
  m.check(CVodeSetMaxNumSteps(m.mem.get(), options.max_steps), "CVodeSetMaxNumSteps");
  m.A.reset(made(SUNDenseMatrix(n, n, ctx), "SUNDenseMatrix"));
  m.LS.reset(made(SUNLinSol_Dense(m.y.get(), m.A.get(), ctx), "SUNLinSol_Dense"));
  m.check(CVodeSetLinearSolver(m.mem.get(), m.LS.get(), m.A.get()), "CVodeSetLinearSolver");
  if (m.jacobian) m.check(CVodeSetJacFn(m.mem.get(), &Impl::jacobian_fn), "CVodeSetJacFn");
  m.check(CVodeSetJacEvalFrequency(m.mem.get(), options.jacobian_reuse_steps),
          "CVodeSetJacEvalFrequency");
  m.check(CVodeSetStabLimDet(m.mem.get(), options.stability_limit_detection ? SUNTRUE : SUNFALSE),
          "CVodeSetStabLimDet");
}

Integrator::~Integrator() = default;

void Integrator::restart(double t0, const std::vector<double>& y0) {
  impl_->load(y0);
  impl_->check(CVodeReInit(impl_->mem.get(), t0, impl_->y.get()), "CVodeReInit");
}

void Integrator::advance(double t_out, std::vector<double>& y) {
  double t_reached = 0.0;
  impl_->check(CVode(impl_->mem.get(), t_out, impl_->y.get(), &t_reached, CV_NORMAL), "CVode");
  const double* d = N_VGetArrayPointer(impl_->y.get());
  y.assign(d, d + N_VGetLength(impl_->y.get()));
}

Integrator::Stats Integrator::stats() const {
  Stats s{};
  void* mem = impl_->mem.get();
  impl_->check(CVodeGetNumSteps(mem, &s.steps), "CVodeGetNumSteps");
  impl_->check(CVodeGetNumRhsEvals(mem, &s.rhs_evals), "CVodeGetNumRhsEvals");
  impl_->check(CVodeGetNumJacEvals(mem, &s.jacobian_evals), "CVodeGetNumJacEvals");
  impl_->check(CVodeGetNumLinRhsEvals(mem, &s.jacobian_rhs_evals), "CVodeGetNumLinRhsEvals");
  impl_->check(CVodeGetNumNonlinSolvIters(mem, &s.nonlinear_iterations),
               "CVodeGetNumNonlinSolvIters");
  impl_->check(CVodeGetNumNonlinSolvConvFails(mem, &s.nonlinear_failures),
               "CVodeGetNumNonlinSolvConvFails");
  impl_->check(CVodeGetNumErrTestFails(mem, &s.error_test_failures), "CVodeGetNumErrTestFails");
  impl_->check(CVodeGetNumLinSolvSetups(mem, &s.linear_setups), "CVodeGetNumLinSolvSetups");
  impl_->check(CVodeGetLastOrder(mem, &s.last_order), "CVodeGetLastOrder");
  impl_->check(CVodeGetLastStep(mem, &s.last_step), "CVodeGetLastStep");
  return s;
}

}  // namespace fmubif
