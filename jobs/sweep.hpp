// `slipfork sweep`: rank 0 drives (or resumes) the trajectory and queues the
// fork tasks of each selected slip as it is detected; the other ranks take
// tasks as they become free; rank 0 alone writes the results.
#pragma once
#include <ostream>
#include <string>

#include "jobs/job.hpp"

namespace slipfork {

// Runs (or continues) the job; the built-in demo when job_path is empty.
// Calls MPI_Init and MPI_Finalize. Prints the job's size first and the
// advance-time table at the end; with dry_run only the size, creating nothing.
// solo_replicas: every replica alone instead of batched (the same bits; for comparison).
int sweep_command(const std::string& job_path, std::ostream& out, bool dry_run = false, bool solo_replicas = false);

}  // namespace slipfork
