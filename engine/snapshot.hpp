// Exact snapshots: a DynamicState as native doubles in an HDF5 group, with a
// checksum over every byte the future depends on.
#pragma once
#include <hdf5.h>

#include <cstdint>
#include <stdexcept>
#include <string>

#include "engine/state.hpp"

namespace slipfork {

// A snapshot that fails its checksum or cannot be read.
struct DamagedSnapshot : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::uint64_t checksum(const DynamicState& state);
std::uint64_t checksum(const SceneGeometry& geometry);

void write_snapshot(hid_t group, const DynamicState& state);
DynamicState read_snapshot(hid_t group);  // throws DamagedSnapshot

void write_geometry(hid_t group, const SceneGeometry& geometry);
SceneGeometry read_geometry(hid_t group);  // throws DamagedSnapshot

}  // namespace slipfork
