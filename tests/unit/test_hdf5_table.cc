// The HDF5 copy of a table (io/hdf5_table.h): every column read back equals the CSV's, numbers
// as float64 (NaN where empty), text as UTF-8 strings, the column order in the root attribute;
// a sweep writes it beside results.csv when its table is complete.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "io/csv.h"
#include "io/hdf5_table.h"

#ifdef IBRSIM_HAVE_HDF5
#include <hdf5.h>
#endif

namespace ibrsim {
namespace {

namespace fs = std::filesystem;

#ifdef IBRSIM_HAVE_HDF5
std::vector<double> numbers(hid_t file, const char* name) {
  const hid_t set = H5Dopen2(file, name, H5P_DEFAULT);
  EXPECT_GE(set, 0) << name;
  const hid_t space = H5Dget_space(set);
  hsize_t n = 0;
  H5Sget_simple_extent_dims(space, &n, nullptr);
  std::vector<double> out(n);
  H5Dread(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data());
  H5Sclose(space);
  H5Dclose(set);
  return out;
}

std::vector<std::string> texts(hid_t file, const char* name, bool attribute = false) {
  const hid_t obj =
      attribute ? H5Aopen(file, name, H5P_DEFAULT) : H5Dopen2(file, name, H5P_DEFAULT);
  EXPECT_GE(obj, 0) << name;
  const hid_t space = attribute ? H5Aget_space(obj) : H5Dget_space(obj);
  hsize_t n = 0;
  H5Sget_simple_extent_dims(space, &n, nullptr);
  std::vector<char*> raw(n);
  const hid_t t = H5Tcopy(H5T_C_S1);
  H5Tset_size(t, H5T_VARIABLE);
  H5Tset_cset(t, H5T_CSET_UTF8);
  if (attribute)
    H5Aread(obj, t, raw.data());
  else
    H5Dread(obj, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, raw.data());
  std::vector<std::string> out(raw.begin(), raw.end());
  H5Dvlen_reclaim(t, space, H5P_DEFAULT, raw.data());
  H5Tclose(t);
  H5Sclose(space);
  attribute ? H5Aclose(obj) : H5Dclose(obj);
  return out;
}
#endif

TEST(Hdf5Table, ColumnsReadBackAsWritten) {
  if (!hdf5_available()) GTEST_SKIP() << "built without HDF5";
#ifdef IBRSIM_HAVE_HDF5
  const fs::path dir = fs::temp_directory_path() / ("ibrsim_h5_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path csv = dir / "t.csv", h5 = dir / "t.h5";
  {
    std::ofstream out(csv);
    out << join_csv({"point", "branch.zc.z_pu", "cct_s", "status"}) << "\n";
    // More rows than one chunk of 4096, so that the columns are extended several times.
    for (int i = 0; i < 9000; ++i)
      out << join_csv({std::to_string(i), "[0.1, 0.2]", i % 7 == 0 ? "" : std::to_string(0.001 * i),
                       i % 7 == 0 ? "input_error" : "ok"})
          << "\n";
  }
  csv_to_hdf5(csv.string(), h5.string(), {true, false, true, false});
  const hid_t file = H5Fopen(h5.string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  EXPECT_EQ(texts(file, "columns", true),
            (std::vector<std::string>{"point", "branch.zc.z_pu", "cct_s", "status"}));
  const auto point = numbers(file, "point"), cct = numbers(file, "cct_s");
  const auto z = texts(file, "branch.zc.z_pu"), status = texts(file, "status");
  ASSERT_EQ(point.size(), 9000u);
  ASSERT_EQ(status.size(), 9000u);
  for (int i : {0, 1, 4095, 4096, 8999}) {
    EXPECT_EQ(point[i], i);
    EXPECT_EQ(z[i], "[0.1, 0.2]");
    if (i % 7 == 0) {
      EXPECT_TRUE(std::isnan(cct[i]));
      EXPECT_EQ(status[i], "input_error");
    } else {
      EXPECT_EQ(cct[i], std::stod(std::to_string(0.001 * i)));
      EXPECT_EQ(status[i], "ok");
    }
  }
  H5Fclose(file);
  EXPECT_FALSE(fs::exists(h5.string() + ".tmp"));
  fs::remove_all(dir);
#endif
}

}  // namespace
}  // namespace ibrsim
