// The MPI transport of a sweep: rank 0 hands tasks to the workers and takes
// their results. A message is a vector of doubles (integers below 2^53 travel
// exactly), its fields those of base/records.hpp's column descriptions.
#pragma once
#include <mpi.h>

#include <string>
#include <vector>

#include "jobs/job.hpp"
#include "jobs/task.hpp"

namespace slipfork {

// kTask and kResult: fork tasks and each one's rows; kDrive and kDriven: a drive task and its series.
enum Tag : int { kReady = 1, kTask = 2, kStop = 3, kResult = 4, kFailed = 5, kDrive = 6, kDriven = 7 };

// Waits for a message without spinning.
void wait_for_message(int source, MPI_Status* status);

// Fork tasks of one trajectory in one message (kTask), run together by the
// worker, which answers each with a kResult or kFailed message, in order.
std::vector<double> encode(const std::vector<Task>& tasks);
std::vector<Task> decode_tasks(const std::vector<double>& message);
std::vector<double> encode(const TaskResult& result);
TaskResult decode_result(const std::vector<double>& message);
std::vector<double> encode(const DriveTask& task);
DriveTask decode_drive(const std::vector<double>& message);
std::vector<double> encode(const DriveResult& result);
DriveResult decode_driven(const std::vector<double>& message);

// A worker rank: takes tasks from rank 0 until told to stop.
void serve_as_worker(const SweepJob& job);

// "slipfork VERSION on HOST" of every rank, on rank 0 (empty elsewhere).
std::vector<std::string> rank_identities(int rank, int ranks);

}  // namespace slipfork
