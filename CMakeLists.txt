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

# One library per layer, linked in the order data flows: base (errors, the
# version, the records) -> engine (the physics core) -> storage (HDF5 files,
# LAMMPS and viewer interchange) -> replica -> jobs; analysis (pure functions
# of numbers) sees base only. Each layer compiles against an include root
# that holds its own folder and the folders below it, and nothing else, so an
# include against the order fails to build.
set(layer_roots ${CMAKE_BINARY_DIR}/layers)
function(slipfork_layer name)
  cmake_parse_arguments(L "" "" "SOURCES;SEES;LINKS" ${ARGN})
  set(root ${layer_roots}/${name})
  file(MAKE_DIRECTORY ${root})
  foreach(folder ${name} ${L_SEES})
    if(NOT EXISTS ${root}/${folder})
      file(CREATE_LINK ${CMAKE_SOURCE_DIR}/${folder} ${root}/${folder} SYMBOLIC)
    endif()
  endforeach()
  add_library(slipfork_${name} STATIC ${L_SOURCES})
  # PRIVATE: a layer's root does not leak into the layers above (each has its own)
  target_include_directories(slipfork_${name} PRIVATE ${root})
  target_link_libraries(slipfork_${name} PUBLIC ${L_LINKS})
endfunction()

slipfork_layer(base SOURCES base/version.cpp)
target_compile_definitions(slipfork_base PRIVATE SLIPFORK_VERSION="${PROJECT_VERSION}")

slipfork_layer(analysis SEES base LINKS slipfork_base PkgConfig::FFTW3
  SOURCES
  analysis/slips.cpp
  analysis/advance_time.cpp
  analysis/layers.cpp
  analysis/profile.cpp
  analysis/correlation.cpp
  analysis/spectrum.cpp
  analysis/resonance.cpp
  analysis/ensemble.cpp
)

slipfork_layer(engine SEES base LINKS slipfork_base tomlplusplus::tomlplusplus Eigen3::Eigen
  SOURCES
  engine/config.cpp
  engine/neighbours.cpp
  engine/contact_batch.cpp
  engine/engine.cpp
  engine/batched_engine.cpp
  engine/isa.cpp
  engine/prepare.cpp
)

slipfork_layer(storage SEES base engine LINKS slipfork_engine ${HDF5_C_LIBRARIES}
  SOURCES
  storage/hdf5_util.cpp
  storage/write_layer.cpp
  storage/snapshot.cpp
  storage/trajectory_file.cpp
  storage/results_file.cpp
  storage/lammps_export.cpp
  storage/lammps_import.cpp
  storage/viewer_export.cpp
)
target_include_directories(slipfork_storage PUBLIC ${HDF5_INCLUDE_DIRS})

slipfork_layer(replica SEES base engine storage analysis LINKS slipfork_storage slipfork_analysis
  SOURCES
  replica/perturbation.cpp
  replica/fork.cpp
  replica/replica.cpp
)

slipfork_layer(jobs SEES base engine storage analysis replica LINKS slipfork_replica MPI::MPI_CXX Threads::Threads
  SOURCES
  jobs/commands.cpp
  jobs/driver.cpp
  jobs/file_lock.cpp
  jobs/job.cpp
  jobs/choices.cpp
  jobs/sweep.cpp
  jobs/scheduler.cpp
  jobs/campaign.cpp
  jobs/task.cpp
  jobs/transport.cpp
  jobs/job_size.cpp
  jobs/reduce.cpp
  jobs/selection.cpp
  jobs/progress.cpp
)

# Everything but the command line, so tests and benchmarks link the same code.
add_library(slipfork_core INTERFACE)
target_link_libraries(slipfork_core INTERFACE slipfork_jobs)
target_include_directories(slipfork_core INTERFACE ${CMAKE_SOURCE_DIR})

add_executable(slipfork jobs/main.cpp)
target_link_libraries(slipfork PRIVATE slipfork_core CLI11::CLI11 MPI::MPI_CXX)
set_target_properties(slipfork PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})


add_subdirectory(bench)
enable_testing()
add_subdirectory(tests)
