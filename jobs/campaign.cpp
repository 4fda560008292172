#include "jobs/campaign.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace slipfork {

namespace {

// A drive task covers this much time (rounded to whole snapshot intervals):
// long against the cost of reopening the file, short against the wait of a
// slip's forks for the end of the drive that found it.
constexpr double kDriveSpan = 100.0;

}  // namespace

struct CampaignScheduler::Trajectory {
  Trajectory(const SweepJob& job, std::int64_t number, double dt) : scheduler(job, dt, number), selector(job) {}
  std::int64_t index = 0;
  std::string label;        // "" for a job of one trajectory, else "VARIANT seed N: "
  TrajectoryRecord record;  // as the results file lists it
  std::int64_t step = -1;   // its file's newest snapshot; -1: no file yet
  std::int64_t target = 0;  // trajectory.until (or the file's end, when later), in steps
  std::int64_t span = 0;    // steps per drive task: whole snapshot intervals
  bool drive_out = false;   // a drive task of it is running
  Scheduler scheduler;
  SlipSelector selector;
  std::optional<SlipDetector> detector;
};

void adopt_stored_omegas(SweepJob& job, const ResultsContent& stored) {
  std::vector<std::vector<double>> omegas(job.trajectories.size());  // by trajectory
  for (const auto& r : stored.results)
    if (r.trajectory >= 0 && static_cast<std::size_t>(r.trajectory) < omegas.size())
      omegas[static_cast<std::size_t>(r.trajectory)].push_back(r.pulse.omega);
  for (std::size_t k = 0; k < job.trajectories.size(); ++k) adopt_stored_omegas(job.trajectories[k].omegas, omegas[k]);
}

CampaignScheduler::CampaignScheduler(const SweepJob& job, const std::vector<TrajectoryStart>& starts,
                                     const ResultsContent* stored, std::function<void(const std::string&)> say)
    : job_(job), say_(std::move(say)) {
  for (std::size_t k = 0; k < job_.trajectories.size(); ++k) {
    const TrajectorySpec& spec = job_.trajectories[k];
    const TrajectoryStart& start = starts.at(k);
    const double dt = start.scene.run.dt;
    auto t = std::make_unique<Trajectory>(job_, static_cast<std::int64_t>(k), dt);
    t->index = static_cast<std::int64_t>(k);
    if (job_.campaign)
      t->label = (spec.variant.empty() ? "" : spec.variant + " ") + "seed " + std::to_string(start.scene.seed) + ": ";
    t->record = {spec.variant, start.scene.seed, spec.file, dt};
    const std::int64_t snapshot_every =
        job_.snapshot_every ? std::max<std::int64_t>(1, std::llround(*job_.snapshot_every / dt))
                            : (start.exists ? start.snapshot_every : std::max<std::int64_t>(1, std::llround(50.0 / dt)));
    t->span = snapshot_every * std::max<std::int64_t>(1, std::llround(kDriveSpan / dt / static_cast<double>(snapshot_every)));
    t->target = std::llround(job_.until / dt);
    t->detector.emplace(start.scene.slips.threshold);
    if (stored) t->scheduler.adopt(*stored);
    trajectories_.push_back(std::move(t));
    Trajectory& tr = *trajectories_.back();
    if (start.exists) {
      tr.step = start.step;
      tr.target = std::max(tr.target, tr.step);
      const Series& h = start.history;
      for (std::size_t n = 0; n < h.size(); ++n) observe(tr, h.t[n], h.V_x[n], h.X[n]);
      if (!needs_drive(tr)) finish_selection(tr);
    }
  }
}

CampaignScheduler::~CampaignScheduler() = default;

// Drive on until the selection is complete and every fork after a slip
// (forks.after) has been reached.
bool CampaignScheduler::needs_drive(const Trajectory& t) const {
  if (t.step < 0) return true;
  if (t.step >= t.target) return false;
  return !t.selector.complete() || t.scheduler.deferred() > 0;
}

std::optional<Work> CampaignScheduler::next(const std::function<bool(const Task&)>& preferred) {
  for (auto& t : trajectories_)
    if (!t->drive_out && needs_drive(*t)) {
      t->drive_out = true;
      const std::int64_t from = std::max<std::int64_t>(t->step, 0);
      return Work{DriveTask{t->index, t->step, std::min(t->target, (from / t->span + 1) * t->span)}};
    }
  if (preferred)
    for (auto& t : trajectories_)
      if (auto task = t->scheduler.next_preferred(preferred)) return Work{std::move(*task)};
  for (auto& t : trajectories_)
    if (auto task = t->scheduler.next()) return Work{std::move(*task)};
  return std::nullopt;
}

void CampaignScheduler::observe(Trajectory& t, double time, double vx, double x) {
  if (const auto slip = t.detector->feed(time, vx, x))
    for (const auto& s : t.selector.slip_ended(*slip)) select(t, s);
  for (const auto& s : t.selector.reached(time, t.detector->slipping_since())) select(t, s);
}

void CampaignScheduler::finish_selection(Trajectory& t) {
  for (const auto& s : t.selector.finish()) select(t, s);
  if (const std::size_t dropped = t.scheduler.drop_deferred())
    say_("sweep: " + t.label + std::to_string(dropped) + " fork times after the last slip lie beyond trajectory.until: skipped");
}

void CampaignScheduler::select(Trajectory& t, const SlipRecord& slip) {
  const std::size_t queued = t.scheduler.select(slip, std::max<std::int64_t>(t.step, 0));
  const std::size_t waiting = t.scheduler.deferred();
  char line[256];
  std::snprintf(line, sizeof line, "sweep: %sslip %lld at t_s = %g (size %.4g) selected: %zu fork tasks queued%s", t.label.c_str(),
                static_cast<long long>(slip.index), slip.t_start, slip.size, queued,
                waiting == 0 ? "" : (", " + std::to_string(waiting) + " after it wait for the drive").c_str());
  say_(line);
}

void CampaignScheduler::driven(const DriveTask& task, const DriveResult& result) {
  Trajectory& t = *trajectories_.at(static_cast<std::size_t>(task.trajectory));
  t.drive_out = false;
  t.step = result.step;
  for (const auto& row : result.rows) observe(t, row.t, row.V_x, row.X);
  t.scheduler.release(t.step);
  if (!needs_drive(t)) {
    finish_selection(t);
    char line[160];
    std::snprintf(line, sizeof line, "sweep: %sdriving done at t = %g", t.label.c_str(), driven_to(static_cast<std::size_t>(t.index)));
    say_(line);
  }
}

void CampaignScheduler::completed(const Task& task, const TaskResult& result) {
  trajectories_.at(static_cast<std::size_t>(task.trajectory))->scheduler.completed(task, result);
}

void CampaignScheduler::failed(const Task& task, const std::string& message) {
  trajectories_.at(static_cast<std::size_t>(task.trajectory))->scheduler.failed(task, message);
}

bool CampaignScheduler::exhausted() const {
  for (const auto& t : trajectories_)
    if (t->drive_out || needs_drive(*t) || !t->scheduler.queue_empty()) return false;
  return true;
}

bool CampaignScheduler::driving() const {
  return std::any_of(trajectories_.begin(), trajectories_.end(), [this](const auto& t) { return t->drive_out || needs_drive(*t); });
}

std::vector<TrajectoryRecord> CampaignScheduler::records() const {
  std::vector<TrajectoryRecord> out;
  for (const auto& t : trajectories_) out.push_back(t->record);
  return out;
}

std::vector<SlipRecord> CampaignScheduler::slips() const {
  std::vector<SlipRecord> out;
  for (const auto& t : trajectories_) {
    const auto s = t->scheduler.slips();
    out.insert(out.end(), s.begin(), s.end());
  }
  return out;
}

std::vector<FailedTask> CampaignScheduler::failures() const {
  std::vector<FailedTask> out;
  for (const auto& t : trajectories_) out.insert(out.end(), t->scheduler.failures().begin(), t->scheduler.failures().end());
  return out;
}

std::size_t CampaignScheduler::tasks_done() const {
  std::size_t n = 0;
  for (const auto& t : trajectories_) n += t->scheduler.tasks_done();
  return n;
}

std::size_t CampaignScheduler::tasks_total() const {
  std::size_t n = 0;
  for (const auto& t : trajectories_) n += t->scheduler.tasks_total();
  return n;
}

std::size_t CampaignScheduler::tasks_queued() const {
  std::size_t n = 0;
  for (const auto& t : trajectories_) n += t->scheduler.queued();
  return n;
}

std::size_t CampaignScheduler::tasks_queued(std::int64_t trajectory, std::int64_t slip) const {
  return trajectories_.at(static_cast<std::size_t>(trajectory))->scheduler.queued(slip);
}

std::size_t CampaignScheduler::tasks_left() const {
  std::size_t n = 0;
  for (const auto& t : trajectories_) n += t->scheduler.queued() + t->scheduler.deferred();
  return n;
}

double CampaignScheduler::driven_to(std::size_t trajectory) const {
  const Trajectory& t = *trajectories_.at(trajectory);
  return static_cast<double>(std::max<std::int64_t>(t.step, 0)) * t.record.dt;
}

double CampaignScheduler::earliest_driving() const {
  double earliest = job_.until;
  for (std::size_t k = 0; k < trajectories_.size(); ++k)
    if (trajectories_[k]->drive_out || needs_drive(*trajectories_[k])) earliest = std::min(earliest, driven_to(k));
  return earliest;
}

ReplayedSweep replay(CampaignScheduler& scheduler, int workers, const std::function<double(const Work&)>& duration,
                     const std::function<DriveResult(const DriveTask&)>& drive_outcome,
                     const std::function<TaskResult(const Task&)>& task_outcome, double per_result) {
  return replay_units<Work>(
      workers, [&scheduler] { return scheduler.next(); }, duration,
      [&](const Work& work) {
        if (const auto* drive = std::get_if<DriveTask>(&work)) scheduler.driven(*drive, drive_outcome(*drive));
        else scheduler.completed(std::get<Task>(work), task_outcome(std::get<Task>(work)));
      },
      per_result);
}

}  // namespace slipfork
