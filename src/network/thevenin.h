// Kron reduction of the network to a set of port buses (the converter buses) and the Thevenin
// equivalent at one bus, eq. (3): U_c = U'_g + Z_eq·I_c, with I_c injected into the bus.
#pragma once

#include <map>
#include <vector>

#include <Eigen/Dense>

#include "network/network.h"

namespace ibrsim {

struct Thevenin {
  Complex u_pu;  // open-circuit voltage U'_g (system base, grid source = angle reference)
  Complex z_pu;  // equivalent impedance Z_eq (system base)
};

// Multi-port equivalent: V_ports = u_open + Z · I_ports (injections into the port buses).
struct PortEquivalent {
  Eigen::VectorXcd u_open;
  Eigen::MatrixXcd z;
};

// The buses whose voltage is fixed: ideal sources (z = 0) at their voltage, bolted shunts and
// `extra` shunts (|z| < kZeroImpedancePu) at 0 V. Throws InputError (no location) when two fix
// the same bus to different voltages.
std::map<std::size_t, Complex> fixed_bus_voltages(const Network& net,
                                                  const std::vector<Shunt>& extra = {});

// Reduces the network with `extra` shunts (applied faults) to the port buses. Buses with an
// ideal source (z = 0) or a bolted shunt (|z| < kZeroImpedancePu) have a fixed voltage and are
// eliminated as known voltages. Throws InputError (no location) when the reduced network is
// singular (a bus with no path to a source or to ground) or when two ideal sources fix the same
// bus to different voltages.
PortEquivalent reduce_to_ports(const Network& net, const std::vector<std::size_t>& ports,
                               const std::vector<Shunt>& extra = {});

Thevenin thevenin_at(const Network& net, std::size_t bus, const std::vector<Shunt>& extra = {});

}  // namespace ibrsim
