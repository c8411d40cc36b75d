#include "mbs/sundials.hpp"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

namespace fmubif::mbs {

void check(int flag, const char* what) {
  if (flag < 0)
    throw SundialsError(std::string(what) + " failed with flag " + std::to_string(flag));
}

namespace {
template <class T>
T* check_ptr(T* p, const char* what) {
  if (!p) throw SundialsError(std::string(what) + " returned NULL");
  return p;
}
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
}  // namespace

struct Cvode::Impl {
  Rhs f;
  Eigen::VectorXd y, yd;
  // Declared in creation order; destroyed in reverse (solver memory first, context last).
  std::unique_ptr<std::remove_pointer_t<SUNContext>, ContextDeleter> ctx;
  std::unique_ptr<_generic_N_Vector, VectorDeleter> nv;
  std::unique_ptr<_generic_SUNMatrix, MatrixDeleter> A;
  std::unique_ptr<_generic_SUNLinearSolver, SolverDeleter> LS;
  std::unique_ptr<void, CvodeDeleter> mem;

  static int rhs(realtype t, N_Vector y, N_Vector ydot, void* data) {
    auto* self = static_cast<Impl*>(data);
    const long n = NV_LENGTH_S(y);
    self->y = Eigen::Map<Eigen::VectorXd>(NV_DATA_S(y), n);
    if (!self->f(t, self->y, self->yd) || self->yd.size() != n) return -1;
    Eigen::Map<Eigen::VectorXd>(NV_DATA_S(ydot), n) = self->yd;
    return 0;
  }
};

Cvode::Cvode(Rhs f, double t0, const Eigen::VectorXd& y0, double rtol, double atol)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.f = std::move(f);
  SUNContext ctx = nullptr;
  check(SUNContext_Create(nullptr, &ctx), "SUNContext_Create");
  m.ctx.reset(ctx);
  const sunindextype n = y0.size();
  m.nv.reset(check_ptr(N_VNew_Serial(n, ctx), "N_VNew_Serial"));
  Eigen::Map<Eigen::VectorXd>(NV_DATA_S(m.nv.get()), n) = y0;
  m.mem.reset(check_ptr(CVodeCreate(CV_BDF, ctx), "CVodeCreate"));
  check(CVodeInit(m.mem.get(), &Impl::rhs, t0, m.nv.get()), "CVodeInit");
  check(CVodeSetUserData(m.mem.get(), &m), "CVodeSetUserData");
  check(CVodeSStolerances(m.mem.get(), rtol, atol), "CVodeSStolerances");
  check(CVodeSetMaxNumSteps(m.mem.get(), 1000000), "CVodeSetMaxNumSteps");
  m.A.reset(check_ptr(SUNDenseMatrix(n, n, ctx), "SUNDenseMatrix"));
  m.LS.reset(check_ptr(SUNLinSol_Dense(m.nv.get(), m.A.get(), ctx), "SUNLinSol_Dense"));
  check(CVodeSetLinearSolver(m.mem.get(), m.LS.get(), m.A.get()), "CVodeSetLinearSolver");
}

Cvode::~Cvode() = default;

Eigen::VectorXd Cvode::advance(double t) {
  double tret = 0.0;
  check(CVode(impl_->mem.get(), t, impl_->nv.get(), &tret, CV_NORMAL), "CVode");
  return Eigen::Map<Eigen::VectorXd>(NV_DATA_S(impl_->nv.get()), NV_LENGTH_S(impl_->nv.get()));
}

long Cvode::steps() const {
  long n = 0;
  check(CVodeGetNumSteps(impl_->mem.get(), &n), "CVodeGetNumSteps");
  return n;
}

}  // namespace fmubif::mbs
