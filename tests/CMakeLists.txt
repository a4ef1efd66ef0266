find_package(Catch2 2 REQUIRED)
add_executable(deltatune_tests
  test_main.cpp
)
target_link_libraries(deltatune_tests PRIVATE deltatune::core Catch2::Catch2)
target_compile_definitions(deltatune_tests PRIVATE DELTATUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  DELTATUNE_BINARY="$<TARGET_FILE:deltatune>")
include(Catch)
catch_discover_tests(deltatune_tests)
