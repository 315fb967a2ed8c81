// Issue #26, an open conductor with a negative-sequence current source in the RMS engine
// (rms/negative_sequence_rows.h; docs/MODEL.md §16, "Open conductors with negative-sequence
// sources"). The circuit: a Thevenin source at `src` (z = z2 = z0), a line l1 from `src` to `m`
// whose from end has one or two poles open, a line l2 from `m` to `b`, loads at `m` and `b`, and
// at `b` a converter taken as ideal current sources I1, I2 of given value (the rows' coupling
// alone, whatever law closes the loop). Every element has equal impedances in all three
// sequences, so that the phases do not couple: the hand solution is three independent nodal
// problems (phase p: the source's E_p behind z_s, l1 in phase p only if its pole is closed, the
// converter's phase current I_p = I0 + a^{-p}·I1 + a^{p}·I2 injected at b), whose Fortescue
// components are the break's sequence currents and b's V1, V2. The rows' solution (the positive
// network's rows with the sources' injection pair at F and T, the break's sequences, the V2 of
// the source's bus) must give them within 1e-6 in both formulations, for every pole.
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "core/complex.h"
#include "io/scenario.h"
#include "network/sequence_network.h"
#include "rms/rms_setup.h"
#include "sim/device_set.h"

namespace ibrsim {
namespace {

const Complex kA = std::polar(1.0, 2.0 * kPi / 3.0);
const Complex kZs{0.01, 0.10}, kZ1{0.02, 0.15}, kZ2{0.03, 0.10}, kZm{1.2, 0.4}, kZb{0.9, 0.3};
const Complex kI1 = std::polar(0.4, -0.3), kI2 = std::polar(0.15, 1.1);

std::string pu(Complex z) {
  return fmt::format("[{}, {}]", z.real(), z.imag());
}

Scenario circuit(const std::string& type, const std::string& formulation) {
  const std::string text = fmt::format(
      "[system]\ns_base_mva = 100\nu_base_kv = 230\nf_hz = 50\n"
      "[source.s]\nbus = \"src\"\nu_pu = 1.0\nz_pu = {}\n"
      "[branch.l1]\nfrom = \"src\"\nto = \"m\"\nz_pu = {}\nz0_pu = {}\nb0_pu = 0.0\n"
      "[branch.l2]\nfrom = \"m\"\nto = \"b\"\nz_pu = {}\nz0_pu = {}\nb0_pu = 0.0\n"
      "[load.lm]\nbus = \"m\"\nz_pu = {}\n[load.lb]\nbus = \"b\"\nz_pu = {}\n"
      "[converter.c]\nbus = \"b\"\ns_mva = 50\ni_max_pu = 2.0\ni_d_ref_pu = 0.5\n"
      "i_q_ref_pu = 0.0\npll = {{ kp = 20.0, ki = 1000.0 }}\n"
      "lvrt = {{ strategy = \"traditional\", u_low_pu = 0.9, k_q = 1.0, "
      "negative_sequence = \"vde4120\" }}\n"
      "[fault.f1]\nbranch = \"l1\"\ntype = \"{}\"\nstart_s = 0.05\nduration_s = 1.0\n"
      "[simulation]\nt_end_s = 0.2\nrms_network = \"{}\"\n",
      pu(kZs), pu(kZ1), pu(kZ1), pu(kZ2), pu(kZ2), pu(kZm), pu(kZb), type, formulation);
  return parse_scenario(text, "open_sources.toml");
}

struct Sequences {
  Complex i1, i2, i0;  // through the break, F to F'
  Complex v1_b, v2_b;
};

// The three phase circuits solved one by one (nodes src, m, b).
Sequences hand_solution(const std::array<bool, 3>& open) {
  const std::array<Complex, 3> e = phases_of_sequences(0.0, 1.0, 0.0);
  const std::array<Complex, 3> i = phases_of_sequences(0.0, kI1, kI2);
  std::array<Complex, 3> il{}, vb{};
  for (std::size_t p = 0; p < 3; ++p) {
    Eigen::Matrix3cd y = Eigen::Matrix3cd::Zero();
    Eigen::Vector3cd rhs(e[p] / kZs, 0.0, i[p]);
    y(0, 0) += 1.0 / kZs;
    y(1, 1) += 1.0 / kZm;
    y(2, 2) += 1.0 / kZb;
    auto line = [&](int a, int b, Complex z) {
      y(a, a) += 1.0 / z;
      y(b, b) += 1.0 / z;
      y(a, b) -= 1.0 / z;
      y(b, a) -= 1.0 / z;
    };
    if (!open[p]) line(0, 1, kZ1);
    line(1, 2, kZ2);
    const Eigen::Vector3cd v = y.fullPivLu().solve(rhs);
    il[p] = open[p] ? Complex(0.0) : (v(0) - v(1)) / kZ1;
    vb[p] = v(2);
  }
  const Complex a2 = kA * kA;
  auto pos = [&](const std::array<Complex, 3>& x) { return (x[0] + kA * x[1] + a2 * x[2]) / 3.0; };
  auto neg = [&](const std::array<Complex, 3>& x) { return (x[0] + a2 * x[1] + kA * x[2]) / 3.0; };
  return {pos(il), neg(il), (il[0] + il[1] + il[2]) / 3.0, pos(vb), neg(vb)};
}

// The rows' solution: the positive network's rows are affine in the node voltages (the
// injections fixed), solved by their unit differences.
Sequences rows_solution(const Scenario& s) {
  DeviceSet devices = make_devices(s);
  RmsNetwork net = set_up_rms_network(s, devices);
  EXPECT_NE(net.negative, nullptr);
  const std::vector<bool> active(1, true);
  net.rows->set_topology(active, {});
  net.negative->set_topology(active, {});
  const std::size_t n = net.rows->nodes();
  std::vector<Complex> inj(n, 0.0);
  inj[net.rows->node_of_device(0)] += kI1;
  const std::vector<Complex> i2 = {kI2};
  net.negative->add_fault_injection(i2.data(), inj.data());
  const auto m = static_cast<Eigen::Index>(2 * n);
  std::vector<double> y(2 * n, 0.0), r0(2 * n), r1(2 * n);
  net.rows->residual(y.data(), inj.data(), r0.data());
  Eigen::MatrixXd a(m, m);
  for (Eigen::Index c = 0; c < m; ++c) {
    y[static_cast<std::size_t>(c)] = 1.0;
    net.rows->residual(y.data(), inj.data(), r1.data());
    y[static_cast<std::size_t>(c)] = 0.0;
    for (Eigen::Index r = 0; r < m; ++r)
      a(r, c) = r1[static_cast<std::size_t>(r)] - r0[static_cast<std::size_t>(r)];
  }
  const Eigen::VectorXd x = a.fullPivLu().solve(-Eigen::Map<Eigen::VectorXd>(r0.data(), m));
  for (Eigen::Index k = 0; k < m; ++k) y[static_cast<std::size_t>(k)] = x(k);
  const BreakSequenceSolution b = net.negative->break_solution(y.data(), i2.data());
  const std::size_t bus_b = devices.all[0]->bus(), node_b = net.rows->node_of_device(0);
  return {b.i1, b.i2, b.i0, Complex(y[2 * node_b], y[2 * node_b + 1]),
          net.negative->negative_sequence_voltage_at(
              bus_b, net.negative->solution(y.data(), i2.data()), i2.data())};
}

TEST(OpenConductorSourcesRms, RowsEqualThePhaseByPhaseSolution) {
  for (const std::string formulation : {"ports", "buses"})
    for (const std::string type : {"open_a", "open_b", "open_c", "open_bc", "open_ca", "open_ab"}) {
      const Scenario s = circuit(type, formulation);
      const auto ph = s.faults[0].phases();
      const Sequences want = hand_solution({ph[0], ph[1], ph[2]});
      const Sequences got = rows_solution(s);
      const std::string what = type + " " + formulation;
      EXPECT_LT(std::abs(got.i1 - want.i1), 1e-6) << what << " I1 " << got.i1 << " " << want.i1;
      EXPECT_LT(std::abs(got.i2 - want.i2), 1e-6) << what << " I2 " << got.i2 << " " << want.i2;
      EXPECT_LT(std::abs(got.i0 - want.i0), 1e-6) << what << " I0 " << got.i0 << " " << want.i0;
      EXPECT_LT(std::abs(got.v1_b - want.v1_b), 1e-6) << what << " V1(b)";
      EXPECT_LT(std::abs(got.v2_b - want.v2_b), 1e-6)
          << what << " V2(b) " << got.v2_b << " " << want.v2_b;
      EXPECT_GT(std::abs(want.i2), 1e-3) << what;  // the break carries negative sequence
    }
}

}  // namespace
}  // namespace ibrsim
