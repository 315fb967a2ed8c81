// A table as HDF5 (columnar: one 1-D dataset per column), for tools that read columns rather
// than rows (h5py, pandas.read_hdf via PyTables, MATLAB, Julia's HDF5.jl). Built when CMake
// finds HDF5 (Debian: libhdf5-dev); `hdf5_available()` says whether it was.
#pragma once

#include <string>
#include <vector>

namespace ibrsim {

bool hdf5_available();

// Converts a CSV table (a header line, then rows as csv_field writes them) to HDF5 at `h5_path`,
// written to a temporary name and renamed: dataset "/NAME" per column, float64 (NaN where the
// field is empty) where `numeric[k]`, else a variable-length UTF-8 string; the root attribute
// "columns" lists the names in order. Streams in chunks of rows (memory does not grow with the
// table). Throws OutputError; InputError when HDF5 is not available.
void csv_to_hdf5(const std::string& csv_path, const std::string& h5_path,
                 const std::vector<bool>& numeric);

}  // namespace ibrsim
