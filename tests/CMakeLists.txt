# Every tests/test_*.cpp is part of the suite.
file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(slipfork_tests ${test_sources})
target_link_libraries(slipfork_tests PRIVATE slipfork_core Catch2::Catch2)
target_compile_definitions(slipfork_tests PRIVATE SLIPFORK_BINARY="$<TARGET_FILE:slipfork>"
  SLIPFORK_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(slipfork_tests slipfork)
include(Catch)
catch_discover_tests(slipfork_tests PROPERTIES ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
