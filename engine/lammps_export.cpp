#include "engine/lammps_export.hpp"

namespace slipfork {

void write_lammps_data(const Engine&, std::ostream&) {}  // TODO(helper): implement

}  // namespace slipfork
