// Issue #26 (unbalanced faults), its first part: `[fault.NAME] type` and `z_ground_pu` read and
// validated, run by the EMT engine, and refused with the reason (exit 2) by every phasor
// analysis that sees a fault as a balanced shunt (the RMS engine solves them by sequence
// networks now).
#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli/cli_run.h"

namespace {

using namespace cli;

std::string out_dir(const std::string& name) {
  std::string quoted = "'";
  quoted += (temp_dir() / name).string();
  quoted += '\'';
  return quoted;
}

TEST(UnbalancedFaultsCli, AnUnknownTypeIsRefusedWithTheKeyAndTheAllowedValues) {
  const CliRun r = ibrsim("simulate " + paper("case1") +
                          " --engine emt --set fault.f1.type=lg --out " + out_dir("unknown"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("fault.f1.type"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("abc, ag, bg, cg, ab, bc, ca, abg, bcg, cag"), std::string::npos) << r.err;
}

TEST(UnbalancedFaultsCli, ANegativeGroundResistanceIsRefused) {
  const CliRun r = ibrsim("simulate " + paper("case1") +
                          " --engine emt --set fault.f1.type=ag --set 'fault.f1.z_ground_pu=[-0.1, "
                          "0.0]' --out " +
                          out_dir("negative"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("fault.f1.z_ground_pu"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("non-negative resistance"), std::string::npos) << r.err;
}

TEST(UnbalancedFaultsCli, SequenceImpedancesAreResistiveOrInductive) {
  for (const auto& [set, key, what] :
       {std::tuple{std::string("'source.grid.z0_pu=[-0.1, 0.3]'"), std::string("source.grid.z0_pu"),
                   std::string("non-negative resistance")},
        std::tuple{std::string("'branch.zc.z0_pu=[0.3, -0.3]'"), std::string("branch.zc.z0_pu"),
                   std::string("non-negative reactance")},
        std::tuple{std::string("'branch.zc.z0_pu=[0.0, 0.0]'"), std::string("branch.zc.z0_pu"),
                   std::string("non-zero")},
        std::tuple{std::string("branch.zc.b0_pu=-0.1"), std::string("branch.zc.b0_pu"),
                   std::string("")}}) {
    const CliRun r = ibrsim("simulate " + paper("case1") + " --engine emt --set " + set +
                            " --out " + out_dir("seq"));
    EXPECT_EQ(r.code, 2) << set << "\n" << r.err;
    EXPECT_NE(r.err.find(key), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
  }
}

TEST(UnbalancedFaultsCli, ALineToLineFaultHasNoGroundImpedance) {
  const CliRun r = ibrsim("simulate " + paper("case1") +
                          " --engine emt --set fault.f1.type=bc --set 'fault.f1.z_ground_ohm=[5, "
                          "0]' --out " +
                          out_dir("ll_ground"));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("fault.f1.z_ground_ohm"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("does not touch ground"), std::string::npos) << r.err;
}

TEST(UnbalancedFaultsCli, ThePhasorAnalysesWithoutSequenceNetworksRefuseAnUnbalancedFault) {
  const std::string set = " --set fault.f1.type=bcg";
  const std::string why = "balanced faults only until the sequence networks land (issue #26)";
  // The RMS engine (simulate, cct) and analyze solve them now (test_unbalanced_rms_cli.cc), and
  // the ngspice export writes them (tests/peers/test_ngspice.py).
  for (const std::string& cmd :
       {"domain " + paper("case1") + set,
        "domain '" + std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case1_open_a.toml'"}) {
    const CliRun r = ibrsim(cmd);
    EXPECT_EQ(r.code, 2) << cmd << "\n" << r.err;
    EXPECT_NE(r.err.find("fault.f1.type"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(why), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(cmd.find("case1_open_a") == std::string::npos ? "two-lines-to-ground"
                                                                       : "one-pole-open"),
              std::string::npos)
        << r.err;
  }
}

TEST(UnbalancedFaultsCli, TheEmtEngineRunsEveryTypeAndInterruptsIt) {
  for (const std::string type : {"ag", "bc", "ca", "bcg", "cag"}) {
    const std::string name = "emt_" + type, dir = out_dir(name);
    const CliRun r =
        ibrsim("simulate " + paper("case1") + " --engine emt --set fault.f1.type=" + type +
               " --set 'fault.f1.z_ground_pu=[0.0, 0.0]' --out " + dir);
    ASSERT_EQ(r.code, 0) << type << "\n" << r.err;
    const auto summary =
        nlohmann::json::parse(slurp(temp_dir() / (std::string("emt_") + type) / "summary.json"));
    // Interrupted at current zeros after the clearing command (0.25 s): within a cycle (a
    // phase's current shifts when another phase has opened before it), not the ten cycles after
    // which a current without a zero is forced open.
    const double t = summary["faults"]["f1"]["interrupted_s"].get<double>();
    EXPECT_GT(t, 0.25) << type;
    EXPECT_LT(t, 0.25 + 1.0 / 60.0) << type;
    EXPECT_TRUE(summary["warnings"].empty()) << summary["warnings"];
  }
}

// A line without zero-sequence data takes 3·z and 0.6·b in a scenario with an unbalanced fault,
// and the summary says so; with its data given, or with a balanced fault, nothing is said.
TEST(UnbalancedFaultsCli, TheDefaultZeroSequenceDataIsNoted) {
  auto notes = [&](const std::string& sets, const std::string& name) {
    const CliRun r =
        ibrsim("simulate " + paper("case1") + " --engine emt " + sets + " --out " + out_dir(name));
    EXPECT_EQ(r.code, 0) << r.err;
    const auto summary = nlohmann::json::parse(slurp(temp_dir() / name / "summary.json"));
    return summary.contains("notes") ? summary["notes"].dump() : std::string();
  };
  const std::string defaulted = notes("--set fault.f1.type=ag", "note_default");
  EXPECT_NE(defaulted.find("z0 = 3·z, b0 = 0.6·b"), std::string::npos) << defaulted;
  EXPECT_NE(defaulted.find("zc"), std::string::npos) << defaulted;
  EXPECT_EQ(notes("--set fault.f1.type=ag --set 'branch.zc.z0_pu=[0.3, 0.3]' --set "
                  "branch.zc.b0_pu=0",
                  "note_given"),
            "");
  EXPECT_EQ(notes("", "note_balanced"), "");
}

// A line-to-ground fault on an island without ground in the zero sequence (the bad
// input): Case 1's zc a Dd0 transformer, the fault at the PCC, where only the converter (three
// wires) is. Not a singular matrix: RMS draws exactly no current, EMT next to none (its deltas'
// and filter's high-resistance grounds, 1e-6 and 1e-4 pu), the neutral shifts by U (u0 ≈ 1.09
// pu in both) and both engines say why in the notes.
TEST(UnbalancedFaultsCli, ALineToGroundFaultOnAnUngroundedIslandDrawsNoCurrent) {
  for (const char* engine : {"rms", "emt"}) {
    const std::string name = std::string("island_") + engine;
    const CliRun r = ibrsim("simulate " + paper("case1") + " --engine " + engine +
                            " --set branch.zc.transformer=true --set branch.zc.connection=Dd0 "
                            "--set fault.f1.bus=pcc --set fault.f1.type=ag --out " +
                            out_dir(name));
    ASSERT_EQ(r.code, 0) << r.err;
    const auto summary = nlohmann::json::parse(slurp(temp_dir() / name / "summary.json"));
    ASSERT_TRUE(summary.contains("notes")) << engine;
    EXPECT_NE(summary["notes"].dump().find("no zero-sequence path"), std::string::npos)
        << summary["notes"];
    const Csv csv = read_csv(temp_dir() / name / "timeseries.csv");
    ASSERT_TRUE(csv.col.count("f1.i_a_pu") && csv.col.count("gfl.u0_pu"));
    const std::vector<double>&ia = csv.col.at("f1.i_a_pu"), &u0 = csv.col.at("gfl.u0_pu");
    const double i_max = *std::max_element(ia.begin(), ia.end());
    const double u0_max = *std::max_element(u0.begin(), u0.end());
    if (std::string(engine) == "rms")
      EXPECT_EQ(i_max, 0.0);
    else
      EXPECT_LT(i_max, 1e-3);
    EXPECT_GT(u0_max, 1.0) << engine;
    EXPECT_LT(u0_max, 1.2) << engine;
  }
}

TEST(UnbalancedFaultsCli, TheDefaultTypeIsTheThreePhaseFault) {
  const CliRun a = ibrsim("simulate " + paper("case1") + " --engine emt --out " + out_dir("def"));
  const CliRun b = ibrsim("simulate " + paper("case1") +
                          " --engine emt --set fault.f1.type=abc --out " + out_dir("abc"));
  ASSERT_EQ(a.code, 0) << a.err;
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_EQ(slurp(temp_dir() / "def" / "timeseries.csv"),
            slurp(temp_dir() / "abc" / "timeseries.csv"));
}

// cases/examples/case1_slg.toml: the Case 1 circuit with an a-g fault at the load bus runs in
// EMT with the fault's phase-current channels (phase a only on the fault, none after it), and
// `--channels` chooses them.
TEST(UnbalancedFaultsCli, TheCase1LineToGroundExampleRunsInEmtWithItsFaultChannels) {
  const std::string example =
      std::string("'") + IBRSIM_SOURCE_DIR + "/cases/examples/case1_slg.toml'";
  const CliRun r = ibrsim("simulate " + example + " --engine emt --out " + out_dir("slg"));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string csv = slurp(temp_dir() / "slg" / "timeseries.csv");
  const std::string header = csv.substr(0, csv.find('\n'));
  EXPECT_NE(header.find(",f1.i_a_pu,f1.i_b_pu,f1.i_c_pu"), std::string::npos) << header;
  // Rows: t_s first; find the three columns and check 0.2 s (on the fault) and 0.9 s (after).
  std::vector<std::string> cols;
  for (std::size_t a = 0, b; a <= header.size(); a = b + 1) {
    b = header.find(',', a);
    if (b == std::string::npos) b = header.size();
    cols.push_back(header.substr(a, b - a));
  }
  const auto col = [&](const std::string& name) {
    return static_cast<std::size_t>(std::find(cols.begin(), cols.end(), name) - cols.begin());
  };
  auto row_at = [&](const std::string& t) {
    const auto at = csv.find("\n" + t + ",");
    EXPECT_NE(at, std::string::npos) << t;
    std::vector<double> v;
    std::size_t p = at + 1;
    for (std::size_t k = 0; k < cols.size(); ++k) {
      v.push_back(std::stod(csv.substr(p)));
      p = csv.find_first_of(",\n", p) + 1;
    }
    return v;
  };
  const std::vector<double> on = row_at("0.2"), after = row_at("0.9");
  EXPECT_GT(on[col("f1.i_a_pu")], 1.0);
  EXPECT_EQ(on[col("f1.i_b_pu")], 0.0);
  EXPECT_EQ(on[col("f1.i_c_pu")], 0.0);
  EXPECT_LT(after[col("f1.i_a_pu")], 1e-6);
  const CliRun c = ibrsim("simulate " + example + " --engine emt --channels 'f1.*' --out " +
                          out_dir("slg_channels"));
  ASSERT_EQ(c.code, 0) << c.err;
  const std::string only = slurp(temp_dir() / "slg_channels" / "timeseries.csv");
  EXPECT_EQ(only.substr(0, only.find('\n')), "t_s,f1.i_a_pu,f1.i_b_pu,f1.i_c_pu");
  // The RMS engine runs it too (test_unbalanced_rms_cli.cc).
  EXPECT_EQ(ibrsim("simulate " + example + " --out " + out_dir("slg_rms")).code, 0);
}

// The converter under unbalance (docs/MODEL.md §16): its keys refused with the key (exit 2);
// in EMT the sequence channels of every device, after the faults', and the summary's largest I2.
TEST(UnbalancedFaultsCli, TheNegativeSequenceKeysAndChannels) {
  const std::string example =
      std::string("'") + IBRSIM_SOURCE_DIR + "/cases/examples/case1_slg.toml'";
  for (const auto& [set, key] :
       {std::pair{std::string("converter.gfl.lvrt.negative_sequence=vde"),
                  std::string("converter.gfl.lvrt.negative_sequence")},
        std::pair{std::string("converter.gfl.lvrt.k2=101"), std::string("converter.gfl.lvrt.k2")},
        std::pair{std::string("converter.gfl.lvrt.negative_sequence_angle_deg=95"),
                  std::string("converter.gfl.lvrt.negative_sequence_angle_deg")},
        std::pair{std::string("converter.gfl.pll.type=sogi"),
                  std::string("converter.gfl.pll.type")},
        std::pair{std::string("converter.gfl.pll.ddsrf_filter_hz=-1"),
                  std::string("converter.gfl.pll.ddsrf_filter_hz")}}) {
    const CliRun r =
        ibrsim("simulate " + example + " --engine emt --set " + set + " --out " + out_dir("ns"));
    EXPECT_EQ(r.code, 2) << set << "\n" << r.err;
    EXPECT_NE(r.err.find(key), std::string::npos) << r.err;
  }
  const CliRun r = ibrsim("simulate " + example +
                          " --engine emt --set converter.gfl.lvrt.negative_sequence=vde4120 "
                          "--set converter.gfl.pll.type=ddsrf --out " +
                          out_dir("ns_run"));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string csv = slurp(temp_dir() / "ns_run" / "timeseries.csv");
  const std::string header = csv.substr(0, csv.find('\n'));
  EXPECT_NE(header.find(",f1.i_c_pu,gfl.u1_pu,gfl.u2_pu,gfl.u0_pu,gfl.i1_pu,gfl.i2_pu,"
                        "gfl.i_peak_pu"),
            std::string::npos)
      << header;
  const nlohmann::json s = nlohmann::json::parse(slurp(temp_dir() / "ns_run" / "summary.json"));
  // K2 = k_q = 1.5 on U2 ≈ 0.2 pu, within the phase-current limit: a few tenths of a pu.
  EXPECT_GT(s["converters"]["gfl"]["faults"]["f1"]["max_i2_pu"].get<double>(), 0.1);
  EXPECT_LT(s["converters"]["gfl"]["faults"]["f1"]["max_i2_pu"].get<double>(), 1.0);
}

// Open conductors (issue #26 item 1): `branch` instead of `bus`, no fault impedance.
std::string open_conductor_case(const std::string& fault) {
  std::string text;
  {
    std::ifstream in(std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case1_open_a.toml");
    std::stringstream ss;
    ss << in.rdbuf();
    text = ss.str();
  }
  const auto at = text.find("[fault.f1]");
  const auto end = text.find("[simulation]");
  return text.substr(0, at) + "[fault.f1]\n" + fault + "\n" + text.substr(end);
}

TEST(UnbalancedFaultsCli, OpenConductorKeysAreCheckedWithTheKey) {
  for (const auto& [fault, key, what] : {
           std::tuple{std::string("type = \"open_a\"\nbus = \"load\""), std::string("fault.f1.bus"),
                      std::string("give branch")},
           std::tuple{std::string("type = \"open_a\"\nbus = \"load\"\nbranch = \"zc1\""),
                      std::string("fault.f1.bus"), std::string("give branch")},
           std::tuple{std::string("type = \"open_bc\""), std::string("fault.f1"),
                      std::string("needs branch")},
           std::tuple{std::string("type = \"ag\"\nbranch = \"zc1\""),
                      std::string("fault.f1.branch"), std::string("shunt fault")},
           std::tuple{std::string("type = \"ag\"\nbus = \"load\"\nbranch = \"zc1\""),
                      std::string("fault.f1.branch"), std::string("shunt fault")},
           std::tuple{std::string("type = \"ag\""), std::string("fault.f1.bus"), std::string("")},
           std::tuple{std::string("type = \"open_ab\"\nbranch = \"zc3\""),
                      std::string("fault.f1.branch"), std::string("unknown branch \"zc3\"")},
           std::tuple{std::string("type = \"open_a\"\nbranch = \"zc1\"\nz_pu = [0.0, 0.1]"),
                      std::string("fault.f1.z_pu"), std::string("no fault impedance")},
           std::tuple{
               std::string("type = \"open_ca\"\nbranch = \"zc1\"\nz_ground_ohm = [1.0, 0.0]"),
               std::string("fault.f1.z_ground_ohm"), std::string("no fault impedance")},
           std::tuple{std::string("type = \"open_a\"\nbranch = 3"), std::string("fault.f1.branch"),
                      std::string("")},
       }) {
    const auto file = write_scenario("oc_bad.toml", open_conductor_case(fault));
    for (const std::string engine : {"rms", "emt"}) {
      const CliRun r = ibrsim("simulate '" + file.string() + "' --engine " + engine + " --out " +
                              out_dir("oc_bad"));
      EXPECT_EQ(r.code, 2) << fault << "\n" << r.err;
      EXPECT_NE(r.err.find(key), std::string::npos) << fault << "\n" << r.err;
      EXPECT_NE(r.err.find(what), std::string::npos) << fault << "\n" << r.err;
    }
  }
}

// An open conductor with the converter injecting negative-sequence current: the RMS engine
// runs it (it was refused, exit 2, before the break's coupling; docs/MODEL.md §16), in both
// formulations, and the converter's I2 is K2 = K_q = 1.5 times its U2.
TEST(UnbalancedFaultsCli, TheRmsEngineRunsAnOpenConductorWithANegativeSequenceSource) {
  for (const std::string formulation : {"ports", "buses"}) {
    const std::string name = "oc_ns_" + formulation;
    const CliRun r = ibrsim("simulate '" + std::string(IBRSIM_SOURCE_DIR) +
                            "/cases/examples/case1_open_a.toml' --engine rms --set "
                            "converter.gfl.lvrt.negative_sequence=vde4120 --set "
                            "simulation.rms_network=" +
                            formulation + " --out " + out_dir(name));
    ASSERT_EQ(r.code, 0) << formulation << "\n" << r.err;
    const nlohmann::json s = nlohmann::json::parse(slurp(temp_dir() / name / "summary.json"));
    const double i2 = s["converters"]["gfl"]["faults"]["f1"]["max_i2_pu"].get<double>();
    EXPECT_GT(i2, 0.03) << formulation;
    EXPECT_LT(i2, 0.2) << formulation;
  }
}

TEST(UnbalancedFaultsCli, AnalyzeRefusesAnOpenConductor) {
  const CliRun r =
      ibrsim("analyze '" + std::string(IBRSIM_SOURCE_DIR) + "/cases/examples/case1_open_a.toml'");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("fault.f1.type"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("open conductor"), std::string::npos) << r.err;
}

}  // namespace
