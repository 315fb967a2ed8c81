#include "rms/network_rows.h"

namespace ibrsim {

std::optional<std::size_t> PortRows::node_of_bus(std::size_t bus) const {
  for (std::size_t p = 0; p < ports_->size(); ++p)
    if (ports_->bus_of_port(p) == bus) return p;
  return std::nullopt;
}

void PortRows::residual(const double* y, const Complex* inj, double* r) const {
  const PortEquivalent& eq = *eq_;
  const std::size_t np = ports_->size();
  for (std::size_t p = 0; p < np; ++p) {
    Complex e = Complex(y[2 * p], y[2 * p + 1]) - eq.u_open(static_cast<Eigen::Index>(p));
    for (std::size_t q = 0; q < np; ++q)
      e -= eq.z(static_cast<Eigen::Index>(p), static_cast<Eigen::Index>(q)) * inj[q];
    r[2 * p] = e.real();
    r[2 * p + 1] = e.imag();
  }
}

// Z couples every port to every other.
std::vector<int> PortRows::injection_rows(std::size_t) const {
  std::vector<int> rows(2 * ports_->size());
  for (std::size_t k = 0; k < rows.size(); ++k) rows[k] = static_cast<int>(k);
  return rows;
}

void BusRows::residual(const double* y, const Complex* inj, double* r) const {
  for (std::size_t b = 0; b < net_->size(); ++b) bus_row(*top_, b, y, inj[b], r + 2 * b);
}

std::vector<int> BusRows::voltage_rows(int column) const {
  std::vector<int> rows;
  for (std::size_t k : net_->neighbours(static_cast<std::size_t>(column / 2))) {
    rows.push_back(static_cast<int>(2 * k));
    rows.push_back(static_cast<int>(2 * k + 1));
  }
  return rows;
}

}  // namespace ibrsim
