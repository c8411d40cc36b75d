// Exact directional derivatives of the derivative request (System::solve_tangents) against
// central differences of System::solve, on the double pendulum, the free slider-crank, the
// flexible pendulum (8 independent coordinates, 7 of them modal) and a castored wheel on the
// relaxed tire, at three states each: every column of d(xdd, and the tire's dFy, dMz) /
// d(x, xd, p), p a few seeded parameters (a stiffness, damper coefficients, an applied force, the
// tire states, Cfa, kz), agrees with fourth-order central differences to 1e-6 relative to the
// column's size (columns below 1e-6 of the largest of their output: relative to that), beyond
// the differences' own round-off 10 eps |f| / h.
// Why 1e-6: with steps h = 1e-4 max(1, |x|) the differences carry a truncation error
// ~ h^4 f^(5) / 30 ~ 1e-17 and a round-off error ~ (solve accuracy ~ 1e-14) |f| / h ~ 1e-10 of
// |f|, which in a small column (the flexible body's rigid-motion columns beside its stiff modal
// accelerations) is ~1e-7 of the column; 1e-6 is above that, while a wrong term in the tangents
// (a missing dPhi_q^T lambda, dM qdd or velocity-level term) shows at 1e-3 or more. The round-off
// allowance covers a column that vanishes beside large values (the tire's dFy w.r.t. an angle:
// exact 1e-11, differences 1e-7). Also: all directions in one pass equal the same directions
// taken one lane at a time (to round-off), and the tangent pass leaves the solve's values as
// they were; the JacobianCache serves a subset of a stored Jacobian and expires on any change.
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

#include "check.hpp"
#include "fmi2/model.hpp"
#include "mbs_test_models.hpp"

using namespace fmubif::mbs;

namespace {

// A parameter direction: seed lane `lane` of it, or move it by h (for the differences).
struct ParamDirection {
  const char* name;
  std::function<void(int lane)> seed;  // sets the seed of lane `lane` to 1
  std::function<void()> clear;         // clears the seeds
  std::function<void(double h)> move;  // value += h
  double scale;                        // typical size (step = 1e-5 scale)
};

std::string fmt(const Eigen::MatrixXd& m) {
  std::string r;
  char b[40];
  for (int i = 0; i < m.size(); ++i) std::snprintf(b, sizeof b, " %.10e", m(i)), r += b;
  return r;
}

Eigen::VectorXd xdd_at(System& s, const Eigen::VectorXd& x, const Eigen::VectorXd& xd) {
  Eigen::VectorXd xdd;
  const SolveReport r = s.solve(0.0, x, xd, xdd);
  CHECK(r.ok);
  if (!r.ok) std::printf("%s\n", r.message.c_str());
  return xdd;
}

// Outputs beyond xdd that a model's elements compute (the tire's state rates): value and tangent.
struct Extra {
  std::function<double()> value;
  std::function<Lanes()> tangent;
};

template <class Model>
void check_model(const char* name, const std::vector<Eigen::VectorXd>& xs,
                 const std::vector<Eigen::VectorXd>& xds,
                 std::function<std::vector<ParamDirection>(Model&)> params,
                 std::function<std::vector<Extra>(Model&)> extras = {}) {
  System s;
  Model m(s);
  const int ni = s.n_independent();
  std::vector<ParamDirection> ps = params(m);
  std::vector<Extra> es = extras ? extras(m) : std::vector<Extra>{};
  const int np = static_cast<int>(ps.size()), nd = 2 * ni + np, ne = static_cast<int>(es.size()),
            nout = ni + ne;
  double worst = 0.0, raw = 0.0, lanes_vs_single = 0.0;
  int worst_col = -1;
  for (std::size_t st = 0; st < xs.size(); ++st) {
    const Eigen::VectorXd& x = xs[st];
    const Eigen::VectorXd& xd = xds[st];
    // exact: all directions, in passes of at most kLanes
    Eigen::MatrixXd exact(nout, nd);
    for (int first = 0; first < nd; first += kLanes) {
      const int L = std::min(kLanes, nd - first);
      Eigen::MatrixXd dx = Eigen::MatrixXd::Zero(ni, L), dxd = dx, dxdd;
      for (int l = 0; l < L; ++l) {
        const int j = first + l;
        if (j < ni) dx(j, l) = 1.0;
        else if (j < 2 * ni) dxd(j - ni, l) = 1.0;
        else ps[j - 2 * ni].seed(l);
      }
      const Eigen::VectorXd xdd = xdd_at(s, x, xd);
      const Eigen::VectorXd q0 = s.q(), qdd0 = s.qdd();
      const SolveReport r = s.solve_tangents(dx, dxd, dxdd);
      CHECK(r.ok);
      if (!r.ok) std::printf("%s: %s\n", name, r.message.c_str());
      CHECK(s.q() == q0 && s.qdd() == qdd0);
      for (auto& p : ps) p.clear();
      exact.block(0, first, ni, L) = dxdd;
      for (int e = 0; e < ne; ++e)
        exact.block(ni + e, first, 1, L) = es[e].tangent().head(L).transpose();
    }
    // one lane at a time (the first direction of each kind)
    for (int j : {0, ni, nd - 1}) {
      Eigen::MatrixXd dx = Eigen::MatrixXd::Zero(ni, 1), dxd = dx, dxdd;
      if (j < ni) dx(j, 0) = 1.0;
      else if (j < 2 * ni) dxd(j - ni, 0) = 1.0;
      else ps[j - 2 * ni].seed(0);
      xdd_at(s, x, xd);
      CHECK(s.solve_tangents(dx, dxd, dxdd).ok);
      for (auto& p : ps) p.clear();
      lanes_vs_single = std::max(lanes_vs_single,
                                 (dxdd.col(0) - exact.col(j).head(ni)).cwiseAbs().maxCoeff() /
                                     std::max(1e-300, exact.col(j).head(ni).cwiseAbs().maxCoeff()));
    }
    // central differences, fourth order: (-f(2h) + 8 f(h) - 8 f(-h) + f(-2h)) / 12h
    Eigen::MatrixXd fd(nout, nd);
    Eigen::VectorXd f0(nout), steps(nd);  // the values and the steps, for the round-off bound
    f0.head(ni) = xdd_at(s, x, xd);
    for (int e = 0; e < ne; ++e) f0(ni + e) = es[e].value();
    for (int j = 0; j < nd; ++j) {
      auto at = [&](double step) {
        Eigen::VectorXd xs_ = x, xds_ = xd;
        if (j < ni) xs_(j) += step;
        else if (j < 2 * ni) xds_(j - ni) += step;
        else ps[j - 2 * ni].move(step);
        Eigen::VectorXd f(nout);
        f.head(ni) = xdd_at(s, xs_, xds_);
        for (int e = 0; e < ne; ++e) f(ni + e) = es[e].value();
        if (j >= 2 * ni) ps[j - 2 * ni].move(-step);
        return f;
      };
      const double h = 1e-4 * (j < ni       ? std::max(1.0, std::fabs(x(j)))
                               : j < 2 * ni ? std::max(1.0, std::fabs(xd(j - ni)))
                                            : ps[j - 2 * ni].scale);
      fd.col(j) = (-at(2 * h) + 8 * at(h) - 8 * at(-h) + at(-2 * h)) / (12 * h);
      steps(j) = h;
    }
    // per output kind (accelerations; each extra output): columns near zero relative to the largest
    for (int blk = 0; blk <= ne; ++blk) {
      const int r0 = blk == 0 ? 0 : ni + blk - 1, nr = blk == 0 ? ni : 1;
      const double floor = 1e-6 * fd.middleRows(r0, nr).cwiseAbs().maxCoeff();
      for (int j = 0; j < nd; ++j) {
        // the differences' own round-off, 10 eps |f| / h, is allowed on top (it bounds the noise
        // of a column that vanishes next to large values, e.g. the tire's dFy w.r.t. an angle)
        const double noise = 10 * 2.2e-16 * f0.segment(r0, nr).cwiseAbs().maxCoeff() / steps(j);
        const double e =
            std::max(0.0,
                     (exact.block(r0, j, nr, 1) - fd.block(r0, j, nr, 1)).cwiseAbs().maxCoeff() -
                         noise) /
            std::max(floor, fd.block(r0, j, nr, 1).cwiseAbs().maxCoeff());
        const double e_raw =
            (exact.block(r0, j, nr, 1) - fd.block(r0, j, nr, 1)).cwiseAbs().maxCoeff() /
            std::max(floor, fd.block(r0, j, nr, 1).cwiseAbs().maxCoeff());
        raw = std::max(raw, e_raw);
        if (e > worst) worst = e, worst_col = j;
        if (e > 1e-6 && std::getenv("DEBUG_TANGENTS"))
          std::printf("state %d block %d col %d: exact %s | fd %s\n", static_cast<int>(st), blk, j,
                      fmt(exact.block(r0, j, nr, 1)).c_str(), fmt(fd.block(r0, j, nr, 1)).c_str());
      }
    }
  }
  std::printf(
      "%s: %d states x %d directions (%d x, %d xd, %d parameters), %d outputs: worst column "
      "relative to central differences %.1e, beyond their round-off %.1e (column %d); one lane vs "
      "all lanes %.1e\n",
      name, static_cast<int>(xs.size()), nd, ni, ni, np, nout, raw, worst, worst_col,
      lanes_vs_single);
  CHECK(worst < 1e-6);
  CHECK(lanes_vs_single < 1e-13);
}

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd r(v.size());
  int i = 0;
  for (double a : v) r(i++) = a;
  return r;
}

}  // namespace

int main() {
  using fmubif_test::DoublePendulum;
  using fmubif_test::FlexiblePendulum;
  using fmubif_test::SliderCrank;
  check_model<DoublePendulum>(
      "double pendulum", {vec({0.7, -0.4}), vec({-1.2, 2.0}), vec({0.1, 0.05})},
      {vec({1.5, -2.0}), vec({0.0, 3.0}), vec({-0.5, 0.2})}, [](DoublePendulum& m) {
        auto& k = static_cast<LinearSpringDamper&>(m.spring->law());
        return std::vector<ParamDirection>{
            {"elbow k", [&k](int l) { k.k.d(l) = 1.0; }, [&k] { k.k.d.setZero(); },
             [&k](double h) { k.k.v += h; }, 20.0},
            {"elbow c", [&k](int l) { k.c.d(l) = 1.0; }, [&k] { k.c.d.setZero(); },
             [&k](double h) { k.c.v += h; }, 1.0},
            {"push Fx", [&m](int l) { m.push->F.d(0, l) = 1.0; }, [&m] { m.push->F.d.setZero(); },
             [&m](double h) { m.push->F.v(0) += h; }, 3.0}};
      });
  check_model<SliderCrank>(
      "slider-crank", {vec({0.3}), vec({2.0}), vec({-1.0})}, {vec({2.5}), vec({-4.0}), vec({0.05})},
      [](SliderCrank& m) {
        auto& d = static_cast<ShimmyDamperLaw&>(m.damper->law());
        auto& k = static_cast<LinearSpringDamper&>(m.spring->law());
        return std::vector<ParamDirection>{
            {"damper c2", [&d](int l) { d.c2.d(l) = 1.0; }, [&d] { d.c2.d.setZero(); },
             [&d](double h) { d.c2.v += h; }, 1.0},
            {"damper w0", [&d](int l) { d.w0.d(l) = 1.0; }, [&d] { d.w0.d.setZero(); },
             [&d](double h) { d.w0.v += h; }, 0.5},
            {"spring k", [&k](int l) { k.k.d(l) = 1.0; }, [&k] { k.k.d.setZero(); },
             [&k](double h) { k.k.v += h; }, 150.0}};
      });
  check_model<FlexiblePendulum>(
      "flexible pendulum",
      {vec({0.5, 0.01, -0.004, 0.002, 0.001, -0.003, 0.002, 0.001}),
       vec({-0.8, -0.005, 0.002, 0.0, 0.001, 0.002, -0.001, 0.0}),
       vec({0.05, 0, 0, 0, 0, 0, 0, 0})},
      {vec({1.0, 0.1, -0.05, 0.02, 0.01, 0.03, -0.02, 0.01}),
       vec({-2.0, 0.0, 0.05, 0.0, -0.02, 0.0, 0.01, 0.0}), vec({0.0, 0, 0, 0, 0, 0, 0, 0})},
      [](FlexiblePendulum& m) {
        return std::vector<ParamDirection>{{"push Fy", [&m](int l) { m.push->F.d(1, l) = 1.0; },
                                            [&m] { m.push->F.d.setZero(); },
                                            [&m](double h) { m.push->F.v(1) += h; }, 2.0}};
      });
  using fmubif_test::TiredWheel;
  check_model<TiredWheel>(
      "tired wheel", {vec({0.29, 0.1, 0.0}), vec({0.295, -0.2, 1.0}), vec({0.285, 0.05, -2.0})},
      {vec({0.05, 0.5, 20.0}), vec({-0.1, -1.0, 15.0}), vec({0.0, 0.2, -25.0})},
      [](TiredWheel& m) {
        Tire* t = m.tire;
        t->Fy_state = 150.0;
        t->Mz_state = -8.0;
        return std::vector<ParamDirection>{
            {"Fy state", [t](int l) { t->Fy_state.d(l) = 1.0; }, [t] { t->Fy_state.d.setZero(); },
             [t](double h) { t->Fy_state.v += h; }, 150.0},
            {"Mz state", [t](int l) { t->Mz_state.d(l) = 1.0; }, [t] { t->Mz_state.d.setZero(); },
             [t](double h) { t->Mz_state.v += h; }, 10.0},
            {"Cfa", [t](int l) { t->par.Cfa.d(l) = 1.0; }, [t] { t->par.Cfa.d.setZero(); },
             [t](double h) { t->par.Cfa.v += h; }, 3e4},
            {"kz", [t](int l) { t->par.kz.d(l) = 1.0; }, [t] { t->par.kz.d.setZero(); },
             [t](double h) { t->par.kz.v += h; }, 2e5}};
      },
      [](TiredWheel& m) {
        Tire* t = m.tire;
        return std::vector<Extra>{
            {[t] { return t->dFy; }, [t] { return Lanes(t->tangent.dFy.derivatives()); }},
            {[t] { return t->dMz; }, [t] { return Lanes(t->tangent.dMz.derivatives()); }}};
      });
  // The cache a model serves one-direction FMI calls from: J seed for a subset, invalid on change.
  fmubif::JacobianCache cache;
  std::vector<double> values = {1.0, 2.0, 3.0, 4.0};
  Eigen::MatrixXd J(2, 2);
  J << 1, 2, 3, 4;  // d(values[2], values[3]) / d(values[0], values[1])
  cache.store(values, {0, 1}, {2, 3}, J);
  double seed = 0.5, out[2];
  unsigned missing = 0;
  CHECK(cache.valid(values) && cache.apply({1}, &seed, {3, 2}, out, missing) && out[0] == 2.0 &&
        out[1] == 1.0);
  // Names what it does not cover.
  CHECK(!cache.apply({2}, &seed, {3}, out, missing) && missing == 2);
  values[0] += 1e-12;
  CHECK(!cache.valid(values));
  return fmubif_test::report("mbs_derivatives");
}
