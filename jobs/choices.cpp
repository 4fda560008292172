#include "jobs/choices.hpp"

#include <utility>
#include <vector>

#include "engine/config.hpp"

namespace slipfork {
namespace {

// The value `word` names among `choices`; InputError "WHAT 'WORD': expected A, B or C" otherwise.
template <class T>
T choose(const std::string& word, const std::string& what, const std::vector<std::pair<const char*, T>>& choices) {
  std::string expected;
  for (std::size_t k = 0; k < choices.size(); ++k) {
    if (word == choices[k].first) return choices[k].second;
    expected += (k == 0 ? "" : k + 1 == choices.size() ? " or " : ", ") + std::string(choices[k].first);
  }
  throw InputError(what + " '" + word + "': expected " + expected);
}

}  // namespace

PulseKind parse_kind(const std::string& word, const std::string& what) {
  return choose<PulseKind>(word, what,
                           {{"P+", PulseKind::PressurePlus}, {"P-", PulseKind::PressureMinus},
                            {"sigma+", PulseKind::ShearPlus}, {"sigma-", PulseKind::ShearMinus}});
}

PulseShape parse_shape(const std::string& word, const std::string& what) {
  return choose<PulseShape>(word, what,
                            {{"train", PulseShape::Train}, {"single", PulseShape::Single}, {"sine", PulseShape::Sine}});
}

PulsePlates parse_plates(const std::string& word, const std::string& what) {
  return choose<PulsePlates>(word, what, {{"both", PulsePlates::Both}, {"top", PulsePlates::Top}});
}

AdvanceRule parse_rule(const std::string& word, const std::string& what) {
  return choose<AdvanceRule>(word, what, {{"first", AdvanceRule::First}, {"stay", AdvanceRule::Stay}});
}

ReplicaMode parse_replica_mode(const std::string& word, const std::string& what) {
  return choose<ReplicaMode>(word, what, {{"batched", ReplicaMode::Batched}, {"solo", ReplicaMode::Solo}});
}

ViewerFormat parse_viewer_format(const std::string& word, const std::string& what) {
  return choose<ViewerFormat>(word, what,
                              {{"xyz", ViewerFormat::Xyz}, {"vtk", ViewerFormat::Vtk}, {"lammps-data", ViewerFormat::LammpsData}});
}

}  // namespace slipfork
