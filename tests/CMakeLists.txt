find_package(Catch2 2 REQUIRED)
# Every tests/test_*.cpp joins the one test binary (tests mirror modules: test_robot, test_sim, ...).
file(GLOB DELTATUNE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(deltatune_tests ${DELTATUNE_TEST_SOURCES})
target_link_libraries(deltatune_tests PRIVATE deltatune::core deltatune_timing Catch2::Catch2 yaml-cpp
                      nlohmann_json::nlohmann_json)
add_dependencies(deltatune_tests deltatune)
target_precompile_headers(deltatune_tests PRIVATE <catch2/catch.hpp> <Eigen/Core> <fmt/format.h> <string> <vector>)
# The tests' own code is checks and set-up, the simulations run in the library (-O3): -O1 halves the compile time of
# these Catch-heavy files (measured on test_cli.cpp: 39.6 s at -O3, 21.1 s at -O1), which CI pays twice.
target_compile_options(deltatune_tests PRIVATE -O1)
# test_main.cpp defines CATCH_CONFIG_MAIN before including Catch: it must not see the precompiled header.
set_source_files_properties(test_main.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
target_compile_definitions(deltatune_tests PRIVATE DELTATUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  DELTATUNE_BINARY="$<TARGET_FILE:deltatune>")
include(Catch)
catch_discover_tests(deltatune_tests)
# The MPI tests (tests/test_mpi.cpp, hidden from the discovery above) start mpirun themselves: one ctest entry
# each when the build has the MPI back-end, else one entry that says why they are skipped.
if(MPI_CXX_FOUND)
  target_compile_definitions(deltatune_tests PRIVATE DELTATUNE_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  foreach(name "mpi: tune on 2 ranks gives the single-process gains and history to the last digit"
               "mpi: more ranks than scenario runs gives the same tune"
               "mpi: falsify on 2 ranks finds the single-process worst case"
               "mpi: Ctrl-C on mpirun stops every rank and rank 0 keeps the best so far"
               "mpi: certify --simulate on 2 ranks gives the single-process certificate"
               "mpi: compare --tuned on 2 ranks gives the single-process table"
               "mpi: a command that does not spread its work runs once on rank 0")
    add_test(NAME "${name}" COMMAND deltatune_tests "${name}")
    # Open MPI's own start-up allocations are not ours to report (and its libraries are not instrumented).
    set_tests_properties("${name}" PROPERTIES ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0" TIMEOUT 300)
  endforeach()
else()
  add_test(NAME "mpi: skipped (built without the MPI back-end)"
           COMMAND sh -c "echo 'MPI tests skipped: this build has no MPI back-end (Open MPI not found or DELTATUNE_MPI=OFF)'; exit 77")
  set_tests_properties("mpi: skipped (built without the MPI back-end)" PROPERTIES SKIP_RETURN_CODE 77)
endif()
# The installed package, used from a separate project (tests/consumer). Not in the sanitized build: its library is
# instrumented, and a consumer would need the sanitizer flags too.
if(NOT DELTATUNE_SANITIZE)
  add_test(NAME "install: a separate project finds deltatune and runs the real-time controller"
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties("install: a separate project finds deltatune and runs the real-time controller" PROPERTIES TIMEOUT 600)
else()
  add_test(NAME "install: skipped in the sanitized build"
           COMMAND sh -c "echo 'install test skipped: the sanitized library would need the sanitizer flags in the consumer'; exit 77")
  set_tests_properties("install: skipped in the sanitized build" PROPERTIES SKIP_RETURN_CODE 77)
endif()
# The documentation: every relative link and repository path of README.md and docs/*.md exists, the README stays
# under 400 lines (scripts/check-docs); and the check itself sees a broken link, a missing path and a long README.
add_test(NAME "docs: every link and path of README.md and docs/ exists, the README under 400 lines"
         COMMAND python3 ${PROJECT_SOURCE_DIR}/scripts/check-docs ${PROJECT_SOURCE_DIR})
add_test(NAME "docs: check-docs sees a broken link, a missing path and a README of 400 lines"
         COMMAND sh -c "d=$(mktemp -d) && mkdir $d/docs && printf '# T\\n[x](docs/none.md) [y](#none)\\n`configs/none.yaml`\\n' > $d/README.md && seq 400 >> $d/README.md && out=$(python3 '${PROJECT_SOURCE_DIR}/scripts/check-docs' $d); r=$?; rm -rf $d; echo \"$out\"; test $r = 1 && echo \"$out\" | grep -q 'docs/none.md: no such file' && echo \"$out\" | grep -q 'no heading with that id' && echo \"$out\" | grep -q 'mentions configs/none.yaml' && echo \"$out\" | grep -q '403 lines: expected fewer than 400'")
