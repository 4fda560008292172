cmake_minimum_required(VERSION 3.20)
project(slipfork VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# -O3 without -ffast-math: results must be reproducible bit for bit, and
# fast-math would let the compiler reorder sums between builds.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
# No FMA contraction and no -march=native: every host of a cluster must give
# the same bits. -fno-math-errno and -fno-trapping-math change no result: they
# drop errno bookkeeping around sqrt and let selects replace branches.
add_compile_options(-ffp-contract=off -fno-math-errno -fno-trapping-math)
add_compile_options(-Wall -Wextra -Wpedantic -Wshadow)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(MPI REQUIRED COMPONENTS CXX)
find_package(Threads REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Catch2 2 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)

# The library: everything but the command line, so tests link the same code.
add_library(slipfork_core STATIC
  engine/config.cpp
  engine/neighbours.cpp
  engine/contact_batch.cpp
  engine/engine.cpp
  engine/batched_engine.cpp
  engine/isa.cpp
  engine/prepare.cpp
  engine/hdf5_util.cpp
  engine/snapshot.cpp
  engine/trajectory_file.cpp
  engine/lammps_export.cpp
  engine/lammps_import.cpp
  engine/viewer_export.cpp
  analysis/slips.cpp
  analysis/advance_time.cpp
  analysis/layers.cpp
  analysis/profile.cpp
  analysis/correlation.cpp
  analysis/spectrum.cpp
  analysis/resonance.cpp
  replica/perturbation.cpp
  replica/fork.cpp
  replica/replica.cpp
  jobs/commands.cpp
  jobs/driver.cpp
  jobs/file_lock.cpp
  jobs/job.cpp
  jobs/results_file.cpp
  jobs/choices.cpp
  jobs/sweep.cpp
  jobs/reduce.cpp
  jobs/selection.cpp
  jobs/progress.cpp
)
target_include_directories(slipfork_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
target_link_libraries(slipfork_core PUBLIC ${HDF5_C_LIBRARIES} tomlplusplus::tomlplusplus Eigen3::Eigen MPI::MPI_CXX
  PkgConfig::FFTW3 Threads::Threads)
target_compile_definitions(slipfork_core PUBLIC SLIPFORK_VERSION="${PROJECT_VERSION}")

add_executable(slipfork jobs/main.cpp)
target_link_libraries(slipfork PRIVATE slipfork_core CLI11::CLI11 MPI::MPI_CXX)
set_target_properties(slipfork PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})


add_subdirectory(bench)
enable_testing()
add_subdirectory(tests)
