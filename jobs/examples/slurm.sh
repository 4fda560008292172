#!/bin/bash
# The Fig. 2c sweep (fig2c.toml) across nodes under Slurm:
#
#   cp jobs/examples/fig2c.toml jobs/examples/slurm.sh /shared/scratch/fig2c/
#   cd /shared/scratch/fig2c && sbatch slurm.sh
#
# Resume: resubmit the same script from the same directory (sbatch slurm.sh). A job killed at
# its time limit, by a node failure or by scancel leaves the last complete version of both
# files; the next run continues the trajectory from its newest snapshot and runs only the
# replicas that fig2c_results.h5 does not hold yet. The results are bitwise the same whatever
# the number of ranks or of resubmissions. `slipfork status fig2c_results.h5` says where it
# stands (run it on a login node; it only reads).
#
# Files: the job directory (the submit directory, where fig2c.toml, the trajectory file
# fig2c_traj.h5 and the results file fig2c_results.h5 live) must be on a filesystem that every
# node sees at the same path (NFS, Lustre, GPFS, BeeGFS): the workers read the fork snapshots
# from fig2c_traj.h5. Rank 0 is the only writer of both files (it drives the trajectory,
# detects the slips, hands out one fork time per task and records every result); the other
# ranks only read the trajectory and run replicas. Each write hard-links the previous file into
# FILE.seg/ as a segment (a copy where the filesystem has no hard links), writes the new main
# file to FILE.tmp and renames it over FILE, the one commit point: a kill at any moment leaves
# the last complete version (docs/files.md). Move or copy each .h5 together with its .h5.seg/
# folder.
#
# Sizing: 90 tasks (3 slips x 30 fork times), each ~350,000 replica steps of the 1000-grain
# scene (16 frequencies x 4 kinds, dt / k up to k = 10), about 18 s on one core; so up to 91
# ranks are useful (rank 0 plus one worker per task). Rank 0 first drives the trajectory alone
# to the end of the first large slip (t ~ 4450, about a minute) before any worker has a task; to
# keep a large allocation from waiting, make the trajectory beforehand in a one-core job:
#   slipfork run --until 12000 --out fig2c_traj.h5
# (the sweep then finds it already driven; driving stops at trajectory.until in any case).
#
#SBATCH --job-name=fig2c
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=32
#SBATCH --cpus-per-task=1
#SBATCH --time=01:00:00
#SBATCH --output=fig2c-%j.out

set -euo pipefail

# the site's MPI and HDF5, e.g.:  module load openmpi hdf5
SLIPFORK=${SLIPFORK:-slipfork}   # or the full path of build/slipfork on the shared filesystem

cd "${SLURM_SUBMIT_DIR:-.}"
echo "fig2c on ${SLURM_JOB_NUM_NODES:-?} nodes, ${SLURM_NTASKS:-?} ranks: $(date)"
[[ -f fig2c_results.h5 ]] && "$SLIPFORK" status fig2c_results.h5 || true

# Open MPI's mpirun takes the node list and rank count from the Slurm allocation
# (srun --mpi=pmix "$SLIPFORK" sweep fig2c.toml works as well where Slurm is built with PMIx).
mpirun "$SLIPFORK" sweep fig2c.toml > fig2c_table.csv

"$SLIPFORK" status fig2c_results.h5
echo "advance times in fig2c_table.csv; curves: $SLIPFORK table fig2c_results.h5 --curves"
