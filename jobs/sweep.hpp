// `slipfork sweep`: rank 0 drives (or resumes) the trajectory and queues the
// fork tasks of each selected slip as it is detected; the other ranks take
// tasks as they become free; rank 0 alone writes the results.
#pragma once
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "jobs/job.hpp"
#include "jobs/results_file.hpp"

namespace slipfork {

// Runs (or continues) the job; the built-in demo when job_path is empty.
// Calls MPI_Init and MPI_Finalize. Prints the advance-time table at the end.
int sweep_command(const std::string& job_path, std::ostream& out);

// slip,t_s,size,kind,shape,alpha,omega,dt_a,note
void write_advance_table(const ResultsContent& results, double beta, std::ostream& out);
// slip,kind,shape,alpha,omega,t,dx,response
void write_curves(const ResultsContent& results, std::ostream& out);

int table_command(const std::string& path, std::optional<double> beta, bool curves, std::ostream& out);
int status_command(const std::string& path, std::ostream& out);

}  // namespace slipfork
