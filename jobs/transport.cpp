#include "jobs/transport.hpp"

#include <chrono>
#include <cstdio>
#include <thread>
#include <type_traits>

#include "base/version.hpp"

namespace slipfork {
namespace {

// Appends every field a walker visits / reads them back in the same order.
struct Writer {
  std::vector<double>& out;
  template <class T>
  void operator()(const char*, const T& field) const {
    out.push_back(static_cast<double>(field));
  }
};
struct Reader {
  const std::vector<double>& in;
  std::size_t& at;
  template <class T>
  void operator()(const char*, T& field) const {
    if constexpr (std::is_enum_v<T>) field = static_cast<T>(static_cast<int>(in.at(at++)));
    else field = static_cast<T>(in.at(at++));
  }
};

}  // namespace

// Open MPI's blocking probe polls a core at full speed, which on a machine
// with as many ranks as cores takes it from the ranks doing replica work. A
// task lasts about a second, so a millisecond of latency costs nothing.
void wait_for_message(int source, MPI_Status* status) {
  int flag = 0;
  while (true) {
    MPI_Iprobe(source, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, status);
    if (flag) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

namespace {

void append(const Task& t, std::vector<double>& v) {
  v.insert(v.end(), {static_cast<double>(t.trajectory), static_cast<double>(t.slip), static_cast<double>(t.fork_step),
                     t.relax ? 1.0 : 0.0, static_cast<double>(t.replicas.size())});
  for (const auto& p : t.replicas) for_each_parameter(p, Writer{v});
}

Task read_task(const std::vector<double>& v, std::size_t& at) {
  Task t{static_cast<std::int64_t>(v.at(at)), static_cast<std::int64_t>(v.at(at + 1)), static_cast<std::int64_t>(v.at(at + 2)),
         {}, v.at(at + 3) != 0.0};
  t.replicas.resize(static_cast<std::size_t>(v.at(at + 4)));
  at += 5;
  for (auto& p : t.replicas) for_each_parameter(p, Reader{v, at});
  return t;
}

}  // namespace

std::vector<double> encode(const std::vector<Task>& tasks) {
  std::vector<double> v{static_cast<double>(tasks.size())};
  for (const Task& t : tasks) append(t, v);
  return v;
}

std::vector<Task> decode_tasks(const std::vector<double>& v) {
  std::vector<Task> out(static_cast<std::size_t>(v.at(0)));
  std::size_t at = 1;
  for (Task& t : out) t = read_task(v, at);
  return out;
}

std::vector<double> encode(const DriveTask& t) {
  return {static_cast<double>(t.trajectory), static_cast<double>(t.from_step), static_cast<double>(t.to_step)};
}

DriveTask decode_drive(const std::vector<double>& v) {
  return {static_cast<std::int64_t>(v.at(0)), static_cast<std::int64_t>(v.at(1)), static_cast<std::int64_t>(v.at(2))};
}

std::vector<double> encode(const DriveResult& r) {
  std::vector<double> v{static_cast<double>(r.step), r.seconds};
  for (const auto& row : r.rows) v.insert(v.end(), {row.t, row.V_x, row.X});
  return v;
}

DriveResult decode_driven(const std::vector<double>& v) {
  DriveResult r{{}, static_cast<std::int64_t>(v.at(0)), v.at(1)};
  for (std::size_t at = 2; at + 2 < v.size(); at += 3) r.rows.push_back({v[at], v[at + 1], v[at + 2]});
  return r;
}

// Variable parts (layers, lags) follow their row, preceded by their count.
std::vector<double> encode(const TaskResult& t) {
  std::vector<double> v{t.replica_steps, t.seconds, static_cast<double>(t.rows.size())};
  for (const auto& r : t.rows) {
    for_each_column(r, Writer{v});
    v.insert(v.end(), {r.norm, static_cast<double>(r.layers.size())});
    for (const auto& layer : r.layers) v.insert(v.end(), {static_cast<double>(layer.layer), layer.dx});
  }
  v.push_back(static_cast<double>(t.relaxations.size()));
  for (const auto& r : t.relaxations) {
    for_each_relax_column(r, Writer{v});
    v.push_back(static_cast<double>(r.lag.size()));
    v.insert(v.end(), r.lag.begin(), r.lag.end());
    v.insert(v.end(), r.C.begin(), r.C.end());
  }
  return v;
}

TaskResult decode_result(const std::vector<double>& v) {
  TaskResult t;
  std::size_t at = 0;
  auto next = [&]() { return v.at(at++); };
  auto next_count = [&]() { return static_cast<std::size_t>(next()); };
  t.replica_steps = next();
  t.seconds = next();
  t.rows.resize(next_count());
  for (auto& r : t.rows) {
    for_each_column(r, Reader{v, at});
    r.norm = next();
    r.layers.resize(next_count());
    for (auto& layer : r.layers) {
      layer.layer = static_cast<int>(next());
      layer.dx = next();
    }
  }
  t.relaxations.resize(next_count());
  for (auto& r : t.relaxations) {
    for_each_relax_column(r, Reader{v, at});
    const std::size_t n = next_count();
    for (std::size_t k = 0; k < n; ++k) r.lag.push_back(next());
    for (std::size_t k = 0; k < n; ++k) r.C.push_back(next());
  }
  return t;
}

void serve_as_worker(const SweepJob& job) {
  TaskCache cache;
  MPI_Send(nullptr, 0, MPI_DOUBLE, 0, kReady, MPI_COMM_WORLD);
  while (true) {
    MPI_Status status;
    wait_for_message(0, &status);
    int length = 0;
    MPI_Get_count(&status, MPI_DOUBLE, &length);
    std::vector<double> buffer(static_cast<std::size_t>(length));
    MPI_Recv(buffer.data(), length, MPI_DOUBLE, 0, status.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (status.MPI_TAG == kStop) return;
    auto fail = [](const std::string& what) {
      MPI_Send(what.data(), static_cast<int>(what.size()), MPI_CHAR, 0, kFailed, MPI_COMM_WORLD);
    };
    if (status.MPI_TAG == kDrive) {
      try {
        const auto message = encode(run_drive(job, decode_drive(buffer)));
        MPI_Send(message.data(), static_cast<int>(message.size()), MPI_DOUBLE, 0, kDriven, MPI_COMM_WORLD);
      } catch (const std::exception& e) {
        fail(e.what());
      }
      continue;
    }
    // one message per task, in the order sent
    for (const TaskOutcome& outcome : run_tasks(job, decode_tasks(buffer), cache)) {
      if (!outcome.result) {
        fail(outcome.failure);
        continue;
      }
      const auto message = encode(*outcome.result);
      MPI_Send(message.data(), static_cast<int>(message.size()), MPI_DOUBLE, 0, kResult, MPI_COMM_WORLD);
    }
  }
}

std::vector<std::string> rank_identities(int rank, int ranks) {
  constexpr int kIdentity = 512;
  std::vector<char> identity(kIdentity, '\0'), identities(rank == 0 ? static_cast<std::size_t>(kIdentity * ranks) : 0);
  char host[MPI_MAX_PROCESSOR_NAME] = "";
  int length = 0;
  MPI_Get_processor_name(host, &length);
  std::snprintf(identity.data(), kIdentity, "slipfork %s on %s", code_version().c_str(), host);
  MPI_Gather(identity.data(), kIdentity, MPI_CHAR, identities.data(), kIdentity, MPI_CHAR, 0, MPI_COMM_WORLD);
  std::vector<std::string> out;
  for (int r = 0; rank == 0 && r < ranks; ++r) out.emplace_back(&identities[static_cast<std::size_t>(r * kIdentity)]);
  return out;
}

}  // namespace slipfork
