// A table as HDF5 (columnar: one 1-D dataset per column), for tools that read columns rather
// than rows (h5py, pandas.read_hdf via PyTables, MATLAB, Julia's HDF5.jl). The writer is a
// plugin, libibrsim_hdf5.so (io/hdf5_plugin.cc), built when CMake finds HDF5 (Debian:
// libhdf5-dev) and opened with dlopen the first time it is needed, so that a process that
// writes no HDF5 does not load HDF5's libraries; `hdf5_available()` says whether it opens.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace ibrsim {

// True when the plugin opens: beside the program or library that holds this code, else where
// the build put it.
bool hdf5_available();

// Converts a CSV table (a header line, then rows as csv_field writes them) to HDF5 at `h5_path`,
// written to a temporary name and renamed: dataset "/NAME" per column, float64 (NaN where the
// field is empty) where `numeric[k]`, else a variable-length UTF-8 string; the root attribute
// "columns" lists the names in order. Streams in chunks of rows (memory does not grow with the
// table). Throws OutputError; InputError when HDF5 is not available (with the plugin's path and
// dlopen's reason).
void csv_to_hdf5(const std::string& csv_path, const std::string& h5_path,
                 const std::vector<bool>& numeric);

}  // namespace ibrsim

// The plugin's entry point, C linkage (looked up with dlsym, never linked): writes the table,
// returns 0, or returns 1 with the failing file in `path` and the reason in `reason` (each at
// most text_size bytes, NUL-terminated).
extern "C" int ibrsim_csv_to_hdf5(const char* csv_path, const char* h5_path,
                                  const unsigned char* numeric, std::size_t columns, char* path,
                                  char* reason, std::size_t text_size);
