#!/usr/bin/env bash
# The README's two Quick-start commands:
#   bash jobs/quickstart.sh run    build, then run the built-in demo sweep under mpirun and print its table
#   bash jobs/quickstart.sh test   build, then run the test suite
# Enough on a fresh Debian machine as root: missing packages are installed first.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake libeigen3-dev libhdf5-dev libopenmpi-dev openmpi-bin libcli11-dev catch2
          libtomlplusplus-dev libfftw3-dev pkg-config python3-h5py python3-numpy)
# the demo's figure: Debian's matplotlib
if [ "${1:-}" = run ]; then packages+=(python3-matplotlib); fi
source jobs/install_missing.sh
install_missing "${packages[@]}"

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)"

# Open MPI refuses root and oversubscription unless told.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1

case "${1:-}" in
  run)
    # The built-in demo sweep on every core: drives scene `paper` to its first
    # slip of 0.05 to 0.2 d, forks P+ replicas at 12 frequencies before it and
    # prints the advance-time table, then the resonance and the figure of dt_a
    # against omega. It continues demo_traj.h5 / demo_results.h5 if an earlier
    # run left them.
    mpirun --oversubscribe -np "$(nproc)" build/slipfork sweep
    echo
    echo "# the resonance: slipfork resonance demo_results.h5"
    build/slipfork resonance demo_results.h5
    echo
    /usr/bin/python3 analysis/figures.py advance demo_results.h5 -o demo_advance.png --slipfork build/slipfork
    ;;
  test)
    ctest --test-dir build --output-on-failure -j"$(nproc)"
    ;;
  *)
    echo "usage: bash jobs/quickstart.sh run|test" >&2
    exit 2
    ;;
esac
