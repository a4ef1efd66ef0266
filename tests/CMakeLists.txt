find_package(Catch2 2 REQUIRED)
# Every tests/test_*.cpp joins the one test binary (tests mirror modules: test_robot, test_sim, ...).
file(GLOB DELTATUNE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(deltatune_tests ${DELTATUNE_TEST_SOURCES})
target_link_libraries(deltatune_tests PRIVATE deltatune::core Catch2::Catch2 yaml-cpp)
add_dependencies(deltatune_tests deltatune)
target_precompile_headers(deltatune_tests PRIVATE <catch2/catch.hpp> <Eigen/Core> <fmt/format.h> <string> <vector>)
# test_main.cpp defines CATCH_CONFIG_MAIN before including Catch: it must not see the precompiled header.
set_source_files_properties(test_main.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
target_compile_definitions(deltatune_tests PRIVATE DELTATUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  DELTATUNE_BINARY="$<TARGET_FILE:deltatune>")
include(Catch)
catch_discover_tests(deltatune_tests)
