// Stability domains (Fig. 12) and critical clearing times on the ideal model: the two domain
// methods agree, the decoupled domain is larger, and the CCT of full simulations is where the
// on-fault trajectory leaves the domain.
#include <cmath>

#include <gtest/gtest.h>

#include "analysis/domain.h"
#include "analysis/grid_codes.h"
#include "core/error.h"
#include "devices/gfl_converter/ideal_converter.h"
#include "io/scenario.h"
#include "network/thevenin.h"
#include "studies/cct.h"

namespace ibrsim {
namespace {

Scenario fig12(const char* strategy) {
  return load_scenario(std::string(IBRSIM_SOURCE_DIR) + "/cases/paper/fig12.toml",
                       {std::string("converter.gfl.lvrt.strategy=") + strategy});
}

TEST(Domain, ReverseAndGridAgreeAndTheDecoupledDomainIsLarger) {
  DomainOptions o;
  o.method = DomainMethod::kBoth;
  const DomainResult t = stability_domain(fig12("traditional"), o);
  const DomainResult d = stability_domain(fig12("decoupled"), o);
  ASSERT_TRUE(t.area_reverse && t.area_grid && d.area_reverse && d.area_grid);
  EXPECT_NEAR(*t.area_reverse, *t.area_grid, 0.02);
  EXPECT_NEAR(*d.area_reverse, *d.area_grid, 0.02);
  EXPECT_GT(*d.area_reverse, *t.area_reverse);
  EXPECT_GT(*d.area_grid, *t.area_grid);
  RecordProperty("area_traditional",
                 std::to_string(*t.area_reverse) + " / " + std::to_string(*t.area_grid));
  RecordProperty("area_decoupled",
                 std::to_string(*d.area_reverse) + " / " + std::to_string(*d.area_grid));
}

TEST(Domain, DecoupledPlaneIsThePendulumOfEquation12) {
  // With the θ_v compensation U_c does not depend on δ_c, so U_cq = U·sin(φ − δ): the unstable
  // equilibrium is half a turn from the stable one, and the stable one has
  // s² + K_p·U·s + K_i·U = 0.
  const Scenario s = fig12("decoupled");
  const PllPlane p = make_pll_plane(s, s.converters.front());
  const auto eqs = p.equilibria();
  ASSERT_EQ(eqs.size(), 2u);
  const auto& st = eqs[0].stable ? eqs[0] : eqs[1];
  const auto& un = eqs[0].stable ? eqs[1] : eqs[0];
  EXPECT_NEAR(std::fabs(wrap_pi(un.delta_rad - st.delta_rad)), kPi, 1e-3);
  const IdealConverter c{thevenin_at(s.network, s.converters[0].bus), 1.0, s.converters[0].refs,
                         s.converters[0].lvrt};
  const double u = aligned_points(c).front().u_pu;
  EXPECT_TRUE(st.complex_pair);
  EXPECT_NEAR(st.lambda1, -0.5 * 20.0 * u, 1e-3 * 20.0 * u);  // real part −K_p·U/2
  // The saddle: λ² − K_p·U·λ − K_i·U = 0.
  EXPECT_NEAR(un.lambda1, 0.5 * (20 * u + std::sqrt(400 * u * u + 800 * u)), 1e-2);
  EXPECT_NEAR(un.lambda2, 0.5 * (20 * u - std::sqrt(400 * u * u + 800 * u)), 1e-2);
}

// The time at which the ideal on-fault trajectory, projected into the post-fault plane, stops
// being attracted by the pre-fault equilibrium (forward runs), and the time at which it leaves the
// reverse-method domain.
struct Crossing {
  double forward_s, reverse_s;
};
Crossing crossing(const Scenario& s) {
  const GflConverterParams& conv = s.converters.front();
  const PllPlane post = make_pll_plane(s, conv);
  DomainOptions o;
  const DomainResult dom = stability_domain(s, o);
  const DomainMask mask(dom);
  IdealConverter on{thevenin_at(s.network, conv.bus, {s.faults[0].as_shunt()}), 1.0, conv.refs,
                    conv.lvrt};
  on.lvrt.strategy = LvrtStrategy::kTraditional;  // the on-fault law for both strategies
  const IdealTrajectory tr = integrate_ideal(on, conv.pll, {post.delta_s(), 0.0}, 0.24, 0.6, 1e-5);
  Crossing c{-1, -1};
  for (std::size_t k = 0; k < tr.t_s.size(); ++k) {
    const double d = tr.delta_rad[k];
    const double xi = tr.omega_rad_s[k] - conv.pll.kp * tr.u_pu[k] * std::sin(tr.theta_v_rad[k]);
    if (c.forward_s < 0 && post.settles_at(d, xi) != std::optional<int>(0)) c.forward_s = tr.t_s[k];
    if (c.reverse_s < 0 && !mask.contains(rad_to_deg(d), post.omega(d, xi)))
      c.reverse_s = tr.t_s[k];
    if (c.forward_s >= 0 && c.reverse_s >= 0) break;
  }
  return c;
}

TEST(Cct, FullSimulationsAgreeWithTheDomainWithin2ms) {
  for (const char* strategy : {"traditional", "decoupled"}) {
    const Scenario s = fig12(strategy);  // ideal converter; decoupled switches at clearing
    CctOptions o;
    o.tol_s = 1e-4;
    const CctResult r = critical_clearing_time(s, o);
    ASSERT_TRUE(r.cct_s) << strategy << ": " << r.message;
    const Crossing c = crossing(s);
    EXPECT_NEAR(*r.cct_s, c.forward_s, 2e-3) << strategy;
    EXPECT_NEAR(*r.cct_s, c.reverse_s, 2e-3) << strategy;
    RecordProperty(std::string("cct_") + strategy, std::to_string(*r.cct_s));
  }
}

TEST(Cct, TheDecoupledLawClearsLongerFaults) {
  CctOptions o;
  o.tol_s = 1e-3;
  const CctResult t = critical_clearing_time(fig12("traditional"), o);
  const CctResult d = critical_clearing_time(fig12("decoupled"), o);
  ASSERT_TRUE(t.cct_s && d.cct_s);
  EXPECT_GT(*d.cct_s, *t.cct_s);
  EXPECT_LE(t.hi_s - t.lo_s, 1e-3);
}

TEST(Cct, SaysWhenThereIsNoUnstableDuration) {
  CctOptions o;
  o.max_s = 0.05;
  const CctResult r = critical_clearing_time(fig12("traditional"), o);
  EXPECT_FALSE(r.cct_s);
  EXPECT_NE(r.message.find("no unstable duration below --max-s"), std::string::npos);
  EXPECT_EQ(r.simulations, 2);
}

// The probes depend on `probes` only: one thread and two give the same bracket, and more probes
// per round find the same CCT (within the tolerance) in fewer rounds.
TEST(Cct, ProbesPerRoundNotThreadsDecideTheResult) {
  const Scenario s = fig12("traditional");
  CctOptions o;
  o.tol_s = 1e-4;
  o.probes = 5;
  o.threads = 1;
  const CctResult one = critical_clearing_time(s, o);
  o.threads = 2;
  const CctResult two = critical_clearing_time(s, o);
  ASSERT_TRUE(one.cct_s && two.cct_s);
  EXPECT_EQ(one.lo_s, two.lo_s);
  EXPECT_EQ(one.hi_s, two.hi_s);
  EXPECT_EQ(one.simulations, two.simulations);
  EXPECT_EQ(one.probes, 5);
  o.probes = 2;
  const CctResult tri = critical_clearing_time(s, o);
  ASSERT_TRUE(tri.cct_s);
  EXPECT_NEAR(*one.cct_s, *tri.cct_s, 1e-4);
  // Rounds: 2 + 5·⌈log6(1/1e-4)⌉ = 2 + 5·6 at most, against 2 + 2·⌈log3(1e4)⌉ = 2 + 2·9.
  EXPECT_LE(one.simulations, 2 + 5 * 6);
  EXPECT_LE(tri.simulations, 2 + 2 * 9);
  EXPECT_LT((one.simulations - 2) / 5, (tri.simulations - 2) / 2);
  o.probes = 0;
  EXPECT_THROW(critical_clearing_time(s, o), InputError);
}

TEST(Domain, GridIsTheSameOnOneThreadAndTwo) {
  DomainOptions o;
  o.method = DomainMethod::kGrid;
  o.grid_points = 41;
  o.threads = 1;
  const DomainResult a = stability_domain(fig12("traditional"), o);
  o.threads = 2;
  const DomainResult b = stability_domain(fig12("traditional"), o);
  ASSERT_TRUE(a.area_grid && b.area_grid);
  EXPECT_EQ(*a.area_grid, *b.area_grid);
  EXPECT_EQ(a.grid, b.grid);
}

TEST(GridCodes, CurvesOfTheSummaries) {
  const LvrtCurve& g = lvrt_curve("gbt19963");
  EXPECT_DOUBLE_EQ(g.voltage_at(0.0), 0.2);
  EXPECT_DOUBLE_EQ(g.voltage_at(0.625), 0.2);
  EXPECT_NEAR(g.voltage_at(1.3125), 0.2 + 0.7 * 0.5, 1e-12);  // halfway along the ramp
  EXPECT_DOUBLE_EQ(g.voltage_at(10.0), 0.9);
  const LvrtCurve& p = lvrt_curve("prc024");
  EXPECT_DOUBLE_EQ(p.voltage_at(0.1), 0.0);
  EXPECT_DOUBLE_EQ(p.voltage_at(0.2), 0.45);
  EXPECT_DOUBLE_EQ(p.voltage_at(1.0), 0.65);
  EXPECT_DOUBLE_EQ(p.voltage_at(2.5), 0.75);
  EXPECT_DOUBLE_EQ(p.voltage_at(3.5), 0.9);
  const LvrtCurve& i = lvrt_curve("ieee1547-cat2");
  EXPECT_DOUBLE_EQ(i.voltage_at(0.1), 0.30);
  EXPECT_DOUBLE_EQ(i.voltage_at(0.2), 0.45);
  EXPECT_DOUBLE_EQ(i.voltage_at(2.0), 0.65);
  EXPECT_NEAR(i.voltage_at(4.0), 0.65 + 0.23 * 0.5, 1e-12);
  EXPECT_THROW(lvrt_curve("gbt1996"), InputError);
}

}  // namespace
}  // namespace ibrsim
