// The batched replica engine: every lane equals the same replica run alone
// (Engine) bit for bit, state and history, for every pulse kind and shape,
// when a lane's contacts open and close, and when one lane alone triggers a
// rebuild of the shared list (with the near pairs refreshed between
// builds); lanes that start from different forks of one trajectory; and
// respond_all gives respond()'s responses, one fork's or several forks'.
#include <catch2/catch.hpp>

#include <set>
#include <utility>
#include <vector>

#include "engine/batched_engine.hpp"
#include "storage/snapshot.hpp"
#include "replica_helpers.hpp"

using namespace slipfork;
using namespace slipfork::testing;

namespace {

const PulseKind kKinds[] = {PulseKind::PressurePlus, PulseKind::PressureMinus, PulseKind::ShearPlus,
                            PulseKind::ShearMinus};
const PulseShape kShapes[] = {PulseShape::Train, PulseShape::Single, PulseShape::Sine};

// What each solo run did besides its final state: the steps at which it
// rebuilt its list, and the contacts it had at each of them.
struct SoloRun {
  DynamicState end;
  std::vector<std::int64_t> rebuild_steps;
  std::set<std::pair<int, int>> contacts_seen, contacts_at_end;
};

std::set<std::pair<int, int>> contacts(const DynamicState& s) {
  std::set<std::pair<int, int>> out;
  for (std::size_t n = 0; n < s.contact_i.size(); ++n) out.insert({s.contact_i[n], s.contact_j[n]});
  return out;
}

SoloRun run_solo(const ForkPoint& fork, std::int64_t k, const Perturbation* p, std::int64_t steps) {
  Engine engine = replica_engine(fork, k);
  if (p) install_pulse(engine, fork, *p);
  SoloRun run;
  run.contacts_seen = contacts(engine.capture());
  for (std::int64_t n = 0; n < steps; ++n) {
    const auto builds = engine.neighbours().builds();
    engine.step();
    if (engine.neighbours().builds() != builds) run.rebuild_steps.push_back(engine.step_count());
    if (n % 25 == 0) {
      const auto now = contacts(engine.capture());
      run.contacts_seen.insert(now.begin(), now.end());
    }
  }
  run.end = engine.capture();
  run.contacts_at_end = contacts(run.end);
  return run;
}

// Lane l perturbed by pulses[l] (none: a reference), run as one batch and
// alone; every lane's end state must equal its solo run's.
std::vector<SoloRun> check_lanes_equal_solo(const ForkPoint& fork, std::int64_t k, const std::vector<Perturbation>& pulses,
                                            bool with_reference, std::int64_t steps, BatchedEngine** keep = nullptr) {
  const Engine prototype = replica_engine(fork, k);
  const int lanes = static_cast<int>(pulses.size()) + (with_reference ? 1 : 0);
  auto* batch = new BatchedEngine(prototype, lanes);
  const int offset = with_reference ? 1 : 0;
  for (std::size_t n = 0; n < pulses.size(); ++n)
    batch->set_plate_forcing(offset + static_cast<int>(n), pulse_forcing(fork, pulses[n], batch->step_count(0), batch->dt()),
                             pulses[n].plates == PulsePlates::Both);
  batch->run_steps(steps);
  std::vector<SoloRun> solo;
  for (int l = 0; l < lanes; ++l) {
    solo.push_back(run_solo(fork, k, l < offset ? nullptr : &pulses[l - offset], steps));
    INFO("lane " << l);
    CHECK(divergence(batch->capture(l), solo.back().end).empty());
  }
  if (keep) *keep = batch;
  else delete batch;
  return solo;
}

Perturbation pulse(PulseKind kind, PulseShape shape, double alpha, double omega) {
  Perturbation p;
  p.kind = kind;
  p.shape = shape;
  p.alpha = alpha;
  p.omega = omega;
  p.tau = stick_tau;
  return p;
}

}  // namespace

TEST_CASE("every lane of a batch equals its replica run alone, for every kind and shape", "[batched]") {
  const ForkPoint& fork = stick_fork().fork;
  std::vector<Perturbation> pulses;
  for (const auto kind : kKinds)
    for (const auto shape : kShapes) pulses.push_back(pulse(kind, shape, 0.05, 9.0));
  pulses.push_back(pulse(PulseKind::PressurePlus, PulseShape::Train, 0.0, 9.0));  // alpha = 0: the reference
  // 14 lanes: padded to 16, so the padding is exercised too.
  const std::int64_t steps = std::llround(stick_tau / fork.config.run.dt);
  const auto solo = check_lanes_equal_solo(fork, 1, pulses, true, steps);
  // the alpha = 0 lane is its reference bit for bit, in a batch as alone
  CHECK(divergence(solo.back().end, solo.front().end).empty());
  // and the pulses did something: every other lane's plate moved differently
  for (std::size_t l = 1; l + 1 < solo.size(); ++l) CHECK(solo[l].end.X != solo.front().end.X);
}

TEST_CASE("a batch at step divisor k > 1 equals its replicas alone", "[batched]") {
  const ForkPoint& fork = stick_fork().fork;
  // omega = 300 needs k = 5 at dt = 5e-3: 20 steps of dt / k per period
  const std::vector<Perturbation> pulses{pulse(PulseKind::PressureMinus, PulseShape::Sine, 0.1, 300.0),
                                         pulse(PulseKind::ShearPlus, PulseShape::Train, 0.1, 300.0)};
  const std::int64_t k = step_divisor(300.0, fork.config.run.dt);
  REQUIRE(k > 1);
  check_lanes_equal_solo(fork, k, pulses, true, 600);
}

TEST_CASE("a lane whose contacts open and close, and a rebuild one lane alone triggers, keep every lane exact", "[batched]") {
  const ForkPoint& fork = stick_fork().fork;
  // P- at alpha = 0.5 lifts the plate: contacts open in that lane and close
  // again as the pulse train presses back, and its grains cross the skin
  // while the other lanes' do not; sigma+ at 0.5 drags the plate.
  const std::vector<Perturbation> pulses{pulse(PulseKind::PressureMinus, PulseShape::Train, 0.5, 4.0),
                                         pulse(PulseKind::ShearPlus, PulseShape::Single, 0.5, 4.0)};
  const std::int64_t steps = std::llround(4 * stick_tau / fork.config.run.dt);
  BatchedEngine* batch = nullptr;
  const auto solo = check_lanes_equal_solo(fork, 1, pulses, true, steps, &batch);
  const SoloRun &reference = solo[0], &lifted = solo[1], &dragged = solo[2];

  // The lifted lane's contact set changed (contacts opened and new ones
  // closed) and differs from the reference's at the end.
  const auto start = contacts(replica_engine(fork, 1).capture());
  std::set<std::pair<int, int>> opened, closed;
  for (const auto& c : lifted.contacts_seen)
    if (!lifted.contacts_at_end.count(c)) opened.insert(c);
  for (const auto& c : lifted.contacts_at_end)
    if (!start.count(c)) closed.insert(c);
  CHECK(!opened.empty());
  CHECK(!closed.empty());
  CHECK(lifted.contacts_at_end != reference.contacts_at_end);

  // Some lane rebuilt at a step where another did not: the schedules differ,
  // so the shared list was rebuilt for one lane only and the others ran on.
  std::set<std::int64_t> all;
  for (const auto* run : {&reference, &lifted, &dragged}) all.insert(run->rebuild_steps.begin(), run->rebuild_steps.end());
  bool one_lane_only = false;
  for (const auto s : all) {
    int lanes = 0;
    for (const auto* run : {&reference, &lifted, &dragged})
      lanes += std::count(run->rebuild_steps.begin(), run->rebuild_steps.end(), s) > 0;
    one_lane_only |= lanes == 1;
  }
  CHECK(one_lane_only);
  // the batch built its list at least as often as its busiest lane
  std::size_t busiest = 0;
  for (const auto* run : {&reference, &lifted, &dragged}) busiest = std::max(busiest, run->rebuild_steps.size());
  CHECK(static_cast<std::size_t>(batch->list_builds()) >= busiest);
  // and its near pairs were taken again between builds, fewer than it listed:
  // the force kernel ran on a subset of the list that changed under it
  INFO("near refreshes " << batch->near_refreshes() << ", near pairs " << batch->near_pairs() << " of "
                         << batch->listed_pairs());
  CHECK(batch->near_refreshes() > batch->list_builds() + 1);
  CHECK(batch->near_pairs() < batch->listed_pairs());
  delete batch;
}

TEST_CASE("respond_all gives respond()'s responses bit for bit, batched or solo", "[batched]") {
  const ForkPoint& fork = stick_fork().fork;
  // Mixed step divisors and an alpha = 0 entry. First list: 14 perturbed
  // replicas + the reference at k = 1 (batches of 8 and 7 lanes), 2 + the
  // reference at k = 5 (alone). Second: 8 + the reference at k = 1 (a batch
  // of 8 and one replica alone).
  const std::vector<std::vector<double>> lists{{2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 9.0, 300.0}, {2.0, 3.0, 9.0, 300.0, 4.0}};
  for (const auto& omegas : lists) {
    std::vector<Perturbation> ps;
    for (const double omega : omegas)
      for (const auto kind : {PulseKind::PressurePlus, PulseKind::ShearMinus}) ps.push_back(pulse(kind, PulseShape::Train, 0.02, omega));
    ps.push_back(pulse(PulseKind::PressureMinus, PulseShape::Sine, 0.0, 3.0));
    ReferenceCache one_by_one;
    std::vector<Response> expected;
    for (const auto& p : ps) expected.push_back(respond(fork, p, one_by_one));
    for (const auto mode : {ReplicaMode::Batched, ReplicaMode::Solo}) {
      ReferenceCache cache;
      const auto got = respond_all(fork, ps, cache, mode);
      REQUIRE(got.size() == expected.size());
      for (std::size_t n = 0; n < ps.size(); ++n) {
        INFO("replica " << n << (mode == ReplicaMode::Batched ? " batched" : " solo"));
        CHECK(same_bits(got[n].dX, expected[n].dX));
        CHECK(same_bits(got[n].dZ, expected[n].dZ));
        CHECK(got[n].k == expected[n].k);
        CHECK(same_bits(got[n].normalisation, expected[n].normalisation));
        REQUIRE(got[n].layers.size() == expected[n].layers.size());
        for (std::size_t z = 0; z < got[n].layers.size(); ++z) {
          CHECK(got[n].layers[z].layer == expected[n].layers[z].layer);
          CHECK(same_bits(got[n].layers[z].dx, expected[n].layers[z].dx));
        }
      }
      // one reference per step divisor, as the one-by-one cache ran
      CHECK(cache.runs() == one_by_one.runs());
    }
  }
}

// The stick fork and forks 150 and 700 steps before it: three states of one
// trajectory whose contacts differ, so a batch of their lanes starts from
// the union of three lists.
std::vector<ForkPoint> task_forks() {
  const ForkPoint& last = stick_fork().fork;
  TrajectoryFile file(replica_trajectory().path);
  return {fork_at_step(file, last.step - 700), fork_at_step(file, last.step - 150), last};
}

TEST_CASE("a batch of lanes from several forks equals each replica run alone", "[batched]") {
  const std::vector<ForkPoint> forks = task_forks();
  REQUIRE(contacts(forks[0].state) != contacts(forks[2].state));
  REQUIRE(forks[0].anchor != forks[2].anchor);
  // lanes: fork 0's reference and a P+ train, fork 1's sigma- sine, fork 2's
  // reference and a P- single pulse, fork 0 again (not next to its other lanes)
  const std::vector<std::pair<std::size_t, Perturbation>> lanes{
      {0, pulse(PulseKind::PressurePlus, PulseShape::Train, 0.0, 9.0)},
      {0, pulse(PulseKind::PressurePlus, PulseShape::Train, 0.05, 9.0)},
      {1, pulse(PulseKind::ShearMinus, PulseShape::Sine, 0.05, 4.0)},
      {2, pulse(PulseKind::PressurePlus, PulseShape::Train, 0.0, 9.0)},
      {2, pulse(PulseKind::PressureMinus, PulseShape::Single, 0.05, 6.0)},
      {0, pulse(PulseKind::ShearPlus, PulseShape::Train, 0.05, 3.0)}};
  std::vector<Engine> prototypes;
  for (const auto& f : forks) prototypes.push_back(replica_engine(f, 1));
  std::vector<const Engine*> of_lane;
  for (const auto& [f, p] : lanes) of_lane.push_back(&prototypes[f]);
  BatchedEngine batch(of_lane);
  for (std::size_t l = 0; l < lanes.size(); ++l) {
    const auto& [f, p] = lanes[l];
    CHECK(batch.step_count(static_cast<int>(l)) == forks[f].step);
    if (p.alpha != 0.0)
      batch.set_plate_forcing(static_cast<int>(l), pulse_forcing(forks[f], p, batch.step_count(static_cast<int>(l)), batch.dt()),
                              p.plates == PulsePlates::Both);
  }
  const std::int64_t steps = std::llround(stick_tau / forks[0].config.run.dt);
  batch.run_steps(steps);
  for (std::size_t l = 0; l < lanes.size(); ++l) {
    const auto& [f, p] = lanes[l];
    INFO("lane " << l << ", fork " << f);
    const SoloRun solo = run_solo(forks[f], 1, p.alpha != 0.0 ? &p : nullptr, steps);
    CHECK(divergence(batch.capture(static_cast<int>(l)), solo.end).empty());
  }
}

TEST_CASE("respond_all over several forks gives each fork's respond() responses bit for bit", "[batched]") {
  const std::vector<ForkPoint> forks = task_forks();
  // per fork 3 perturbed replicas at k = 1 and 2 at k = 5 (a group of 4 and
  // one of 3 with its reference): alone per fork, every group but the first
  // fork's k = 1 would run alone or padded; together they fill batches
  std::vector<ForkReplicas> work;
  for (const auto& f : forks) {
    std::vector<Perturbation> ps;
    for (const double omega : {2.0, 5.0, 9.0}) ps.push_back(pulse(PulseKind::PressurePlus, PulseShape::Train, 0.02, omega));
    for (const auto kind : {PulseKind::ShearMinus, PulseKind::PressureMinus}) ps.push_back(pulse(kind, PulseShape::Train, 0.02, 300.0));
    ps.push_back(pulse(PulseKind::PressurePlus, PulseShape::Train, 0.0, 3.0));  // alpha = 0: the reference
    work.push_back({&f, ps});
  }
  ReferenceCache one_by_one;
  std::vector<std::vector<Response>> expected(work.size());
  for (std::size_t f = 0; f < work.size(); ++f)
    for (const auto& p : work[f].perturbations) expected[f].push_back(respond(forks[f], p, one_by_one));
  ReferenceCache cache;
  const auto got = respond_all(work, cache);
  REQUIRE(got.size() == work.size());
  for (std::size_t f = 0; f < work.size(); ++f) {
    REQUIRE(got[f].size() == expected[f].size());
    for (std::size_t n = 0; n < got[f].size(); ++n) {
      INFO("fork " << f << ", replica " << n);
      CHECK(same_bits(got[f][n].dX, expected[f][n].dX));
      CHECK(same_bits(got[f][n].dZ, expected[f][n].dZ));
      CHECK(got[f][n].k == expected[f][n].k);
      REQUIRE(got[f][n].layers.size() == expected[f][n].layers.size());
      for (std::size_t z = 0; z < got[f][n].layers.size(); ++z)
        CHECK(same_bits(got[f][n].layers[z].dx, expected[f][n].layers[z].dx));
    }
  }
  CHECK(cache.runs() == one_by_one.runs());  // one reference per fork and k
}

TEST_CASE("replicas of two forks share batches only where their list builds lie within one skin", "[batched]") {
  const std::vector<ForkPoint> forks = task_forks();
  const ForkPoint& fork = forks[2];
  const double skin = fork.config.neighbour.skin, lx = fork.config.box.lx;
  CHECK(may_share_batches(fork, fork));
  auto moved = [&](double dx, double dZ) {
    ForkPoint f = fork;
    f.state.build_x[7] += dx;  // one grain's build position
    f.state.build_Z += dZ;     // the top plate's
    return f;
  };
  CHECK(may_share_batches(fork, moved(0.95 * skin, 0.0)));
  CHECK_FALSE(may_share_batches(fork, moved(1.05 * skin, 0.0)));
  CHECK_FALSE(may_share_batches(fork, moved(0.0, 1.05 * skin)));
  // across the periodic boundary: the nearest image counts
  CHECK(may_share_batches(fork, moved(lx - 0.95 * skin, 0.0)));
  // forks 700 and 150 steps before it in the stick phase: the same builds or near them
  for (std::size_t f = 0; f < 2; ++f) CHECK(may_share_batches(fork, forks[f]));
}

TEST_CASE("a unit takes the forks whose replicas fill respond_all's batches best", "[batched]") {
  // lane_groups: one group per (k, tau), its reference and its perturbed replicas (alpha = 0 is the reference)
  std::vector<ReplicaParameters> replicas;
  for (const double alpha : {0.02, 0.02, 0.0, 0.02}) replicas.push_back({PulseKind::PressurePlus, PulseShape::Train, 3.0, alpha, 10.0, 1});
  for (int n = 0; n < 2; ++n) replicas.push_back({PulseKind::ShearMinus, PulseShape::Train, 300.0, 0.02, 10.0, 5});
  const std::vector<LaneGroup> groups = lane_groups(replicas);
  REQUIRE(groups.size() == 2);
  CHECK((groups[0].k == 1 && groups[0].lanes == 4));
  CHECK((groups[1].k == 5 && groups[1].lanes == 3));
  // Batches of 8 per fork, counted by hand from batch_size and adds_reference:
  // 5 lanes per fork fill 2 batches over 3 forks (0.667 a fork), 3 over 4,
  // 3 and one alone over 5, 4 over 6, 5 over 7 (35 lanes and a reference),
  // 5 over 8 (0.625 a fork, the least): eight forks.
  CHECK(forks_to_fill({{1, 5}}) == 8);
  // 13: 5 batches over 3 forks (1.667 a fork), 13 over 8 (1.625): eight
  CHECK(forks_to_fill({{1, 13}}) == 8);
  // 8 and 16 fill whole batches at every count: the fewest
  CHECK(forks_to_fill({{1, 8}}) == kFewestForksTogether);
  CHECK(forks_to_fill({{1, 16}}) == kFewestForksTogether);
  // the Fig. 2c-size job's fork: 45 lanes at k = 1, groups of 5 at k = 2, 3, 4, 7 and 10: 23 batch
  // steps a fork over 3 forks (17 + 26 x 2), 21.9 over 8 (45 + 26 x 5), 23 over 5 and 6, more over 4 and 7
  const std::vector<LaneGroup> fig2c{{1, 45}, {2, 5}, {3, 5}, {4, 5}, {7, 5}, {10, 5}};
  CHECK(forks_to_fill(fig2c) == 8);
  // at most 7 (the queue's share for each rank): none of 4 to 7 is 1% below 3's 23
  CHECK(forks_to_fill(fig2c, 7) == 3);
  CHECK(forks_to_fill({{1, 5}}, 2) == 2);
}

TEST_CASE("a unit takes a slip's last forks with it where they would fill their lanes worse alone", "[batched]") {
  // batch steps of n forks of 5 lanes, by hand as above: 1 (one padded batch), 1 2/3 (8 and 2
  // alone), 2, 3, 3 1/3, 4, 5, 5 for n = 1 to 8
  const double by_hand[] = {1.0, 5.0 / 3.0, 2.0, 3.0, 10.0 / 3.0, 4.0, 5.0, 5.0};
  for (std::size_t n = 1; n <= 8; ++n)
    CHECK(static_cast<double>(n) * batch_steps_per_fork({{1, 5}}, n) == Approx(by_hand[n - 1]));
  // 5 left, 3 balanced: 3 then 2 cost 2 + 1 2/3, 4 then 1 cost 3 + 1, all 5 together 3 1/3
  CHECK(forks_for_unit({{1, 5}}, 3, 5) == 5);
  // 3 left, 1 balanced: 1 + 1 2/3 or 1 2/3 + 1 against 2 for the three together
  CHECK(forks_for_unit({{1, 5}}, 1, 3) == 3);
  // 4 left, 3 balanced: 3 then 1 cost 3, as all 4 do: no gain, the balanced count stays
  CHECK(forks_for_unit({{1, 5}}, 3, 4) == 3);
  // never above the most forks together, whatever is left behind
  CHECK(forks_for_unit({{1, 5}}, 8, 10) == 8);
  // enough left for units of their own: the balanced count, even where more would cost less
  CHECK(forks_for_unit({{1, 5}}, 2, 30) == 2);
  // the Fig. 2c-size job's last five forks: 3 and 2 cost 69 + 55 batch steps, the five together 115
  const std::vector<LaneGroup> fig2c{{1, 45}, {2, 5}, {3, 5}, {4, 5}, {7, 5}, {10, 5}};
  CHECK(5.0 * batch_steps_per_fork(fig2c, 5) == Approx(115.0));
  CHECK(2.0 * batch_steps_per_fork(fig2c, 2) == Approx(55.0));
  CHECK(forks_for_unit(fig2c, 3, 5) == 5);
}

TEST_CASE("when a lane's guard fires, respond_all reports the solo engine's error word for word", "[batched]") {
  ForkPoint fork = stick_fork().fork;
  // A guard so tight that the stick phase's own overlaps cross it at once.
  fork.config.guard.max_overlap = 1e-6;
  std::vector<Perturbation> ps;
  for (const double omega : {2.0, 3.0, 4.0, 5.0, 6.0, 7.0}) ps.push_back(pulse(PulseKind::PressurePlus, PulseShape::Train, 0.02, omega));
  std::string solo_error, batched_error;
  try {
    ReferenceCache cache;
    respond(fork, ps.front(), cache);
  } catch (const SimulationError& e) {
    solo_error = e.what();
  }
  try {
    ReferenceCache cache;
    respond_all(fork, ps, cache, ReplicaMode::Batched);  // 6 + the reference: one batch of 8
  } catch (const SimulationError& e) {
    batched_error = e.what();
  }
  REQUIRE(!solo_error.empty());
  CHECK(solo_error.find("overlaps") != std::string::npos);
  CHECK(batched_error == solo_error);
}
