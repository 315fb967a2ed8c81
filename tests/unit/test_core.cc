#include <atomic>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "core/complex.h"
#include "core/error.h"
#include "core/per_unit.h"
#include "core/roots.h"
#include "core/text.h"
#include "core/work_pool.h"

namespace ibrsim {
namespace {

TEST(PerUnit, OhmToPuOnThe230kV100MvaBase) {
  SystemBase b{100.0, 230.0, 60.0};
  EXPECT_DOUBLE_EQ(b.z_base_ohm(), 529.0);
  // The paper's Case 3 fault, Z_f = 10 Ω, and Case 4/5 R_f = 1 Ω = 0.00189 pu (data/ieee9.md).
  EXPECT_NEAR(b.ohm_to_pu({10.0, 0.0}).real(), 10.0 / 529.0, 1e-15);
  EXPECT_NEAR(b.ohm_to_pu({1.0, 0.0}).real(), 0.00189, 5e-6);
  EXPECT_NEAR(b.omega0_rad_s(), 120.0 * kPi, 1e-12);
  EXPECT_DOUBLE_EQ(converter_to_system(120.0, b), 1.2);
}

TEST(Complex, WrapAnglesIntoTheHalfOpenInterval) {
  EXPECT_NEAR(wrap_pi(3.0 * kPi), kPi, 1e-12);
  EXPECT_NEAR(wrap_pi(-kPi), kPi, 1e-12);
  EXPECT_NEAR(wrap_180(-190.0), 170.0, 1e-12);
  EXPECT_NEAR(wrap_180(540.0), 180.0, 1e-9);
  EXPECT_NEAR(rad_to_deg(deg_to_rad(37.5)), 37.5, 1e-12);
}

TEST(Text, EditDistanceAndSuggestions) {
  EXPECT_EQ(edit_distance("kitten", "sitting"), 3);
  EXPECT_EQ(edit_distance("", "abc"), 3);
  const std::vector<std::string> keys{"kp", "ki", "strategy", "u_low_pu"};
  EXPECT_EQ(closest_match("stratgy", keys), "strategy");
  EXPECT_EQ(closest_match("u_lo_pu", keys), "u_low_pu");
  EXPECT_EQ(closest_match("completely_different", keys), "");
  EXPECT_EQ(join(keys), "kp, ki, strategy, u_low_pu");
}

TEST(Roots, BrentFindsTheRootOfACubic) {
  auto f = [](double x) { return x * x * x - 2.0 * x - 5.0; };  // root 2.0945514815423265
  EXPECT_NEAR(brent_root(f, 2.0, 3.0), 2.0945514815423265, 1e-12);
}

TEST(Roots, AllRootsFindsEverySignChange) {
  auto f = [](double x) { return (x - 0.1) * (x - 0.5) * (x - 0.9); };
  const auto r = all_roots(f, 0.0, 1.0, 50);
  ASSERT_EQ(r.size(), 3u);
  EXPECT_NEAR(r[0], 0.1, 1e-12);
  EXPECT_NEAR(r[1], 0.5, 1e-12);
  EXPECT_NEAR(r[2], 0.9, 1e-12);
}

TEST(Roots, AllRootsFindsAKinkRootOnABreakpoint) {
  auto f = [](double x) { return std::fabs(x - 0.3) < 1e-15 ? 0.0 : (x < 0.3 ? -1.0 : 1.0); };
  const auto r = all_roots(f, 0.0, 1.0, 7, {0.3});
  ASSERT_EQ(r.size(), 1u);
  EXPECT_NEAR(r[0], 0.3, 1e-12);
}

TEST(Errors, InputErrorNamesFileLineAndKey) {
  InputError e({"case.toml", 12, {}}, "converter.gfl.pll.ki", "expected a number");
  EXPECT_STREQ(e.what(), "case.toml:12: converter.gfl.pll.ki: expected a number");
  InputError o({"case.toml", 0, "converter.gfl.pll.ki=abc"}, "converter.gfl.pll.ki", "bad");
  EXPECT_STREQ(o.what(), "--set converter.gfl.pll.ki=abc: converter.gfl.pll.ki: bad");
  NumericalError n(0.25, "U_c = 0", "no convergence");
  EXPECT_STREQ(n.what(), "at t = 0.250000 s: no convergence (U_c = 0)");
}

TEST(WorkPool, RunsEveryTaskOnceAcrossBatches) {
  for (int threads : {1, 2, 4}) {
    WorkPool pool(threads);
    EXPECT_EQ(pool.size(), threads);
    for (long n : {0L, 1L, 7L, 1000L}) {
      std::vector<std::atomic<int>> hits(static_cast<std::size_t>(n));
      long last_progress = 0;
      pool.run(
          n, [&](long k) { hits[static_cast<std::size_t>(k)].fetch_add(1); },
          [&](long done) {
            EXPECT_GT(done, last_progress);
            EXPECT_LE(done, n);
            last_progress = done;
          });
      for (const auto& h : hits) EXPECT_EQ(h.load(), 1) << threads << " threads, n = " << n;
    }
  }
}

TEST(WorkPool, TheFirstFailureStopsTheBatchAndIsRethrown) {
  WorkPool pool(2);
  std::atomic<long> ran{0};
  EXPECT_THROW(pool.run(100000,
                        [&](long k) {
                          ran.fetch_add(1);
                          if (k == 10) throw NumericalError(-1.0, "x", "task 10 failed");
                        }),
               NumericalError);
  EXPECT_LT(ran.load(), 100000);
  // The pool is usable after a failure.
  std::atomic<long> sum{0};
  pool.run(10, [&](long k) { sum.fetch_add(k); });
  EXPECT_EQ(sum.load(), 45);
}

}  // namespace
}  // namespace ibrsim
