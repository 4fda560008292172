add_executable(slipfork_tests
  test_main.cpp
)
target_link_libraries(slipfork_tests PRIVATE slipfork_core Catch2::Catch2)
include(Catch)
catch_discover_tests(slipfork_tests)
