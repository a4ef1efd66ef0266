cmake_minimum_required(VERSION 3.25)
project(deltatune VERSION 0.1.0 LANGUAGES CXX)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(DELTATUNE_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(DELTATUNE_TESTS "Build the test suite" ON)
option(DELTATUNE_FUZZ "Build the libFuzzer targets of fuzz/ (clang; scripts/fuzz)" OFF)
option(DELTATUNE_MPI "Spread tune and falsify over MPI ranks when Open MPI is found (mpirun -np N deltatune ...)" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(NLopt REQUIRED)
find_package(Ceres REQUIRED)
find_package(fmt REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(benchmark REQUIRED)
find_package(hwy REQUIRED)  # Google Highway: the batched simulator's SIMD lanes, dispatched at run time
if(DELTATUNE_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # the C API only (the C++ bindings are deprecated)
  find_package(MPI COMPONENTS CXX)
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(DELTATUNE_SANITIZE)
  # Under ASan, Eigen stops trusting glibc's 16-byte malloc alignment and switches to its own offset allocator,
  # while Debian's static libceres.a (not instrumented) keeps plain malloc/free: Eigen buffers crossing that
  # boundary would then be freed by the wrong allocator. Keep Eigen on plain malloc, as in the Release build.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# The developer-invariant checks of base/check.hpp: on in the sanitized, fuzzing and Debug builds, off in Release.
if(DELTATUNE_SANITIZE OR DELTATUNE_FUZZ OR CMAKE_BUILD_TYPE STREQUAL "Debug")
  add_compile_definitions(DELTATUNE_ENABLE_ASSERTS)
endif()

# The library: everything a test needs. The CLI only parses, calls and prints.
# Library sources: every .cpp under src/ except the CLI (one folder per module, docs/design.md §2).
file(GLOB_RECURSE DELTATUNE_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER DELTATUNE_CORE_SOURCES EXCLUDE REGEX "/src/(cli|timing)/")
file(GLOB DELTATUNE_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cli/*.cpp)
add_library(deltatune_core ${DELTATUNE_CORE_SOURCES})
target_include_directories(deltatune_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(deltatune_core PROPERTIES EXPORT_NAME core)
# Lets tests forbid Eigen heap allocation (Eigen::internal::set_is_malloc_allowed(false)) around a simulation.
target_compile_definitions(deltatune_core PUBLIC EIGEN_RUNTIME_NO_MALLOC)
target_link_libraries(deltatune_core PUBLIC Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json PRIVATE yaml-cpp NLopt::nlopt Ceres::ceres hwy::hwy)
# No fused multiply-add anywhere in the library: the batched simulator (src/sim/batch_kernel.cpp) must compute what
# the scalar one computes, operation for operation, on every instruction set it is compiled for.
target_compile_options(deltatune_core PRIVATE -ffp-contract=off)
if(DELTATUNE_SANITIZE)
  # The sanitized build looks for memory and undefined-behaviour errors, not speed, and CI compiles it from scratch:
  # at -O1 (ASan's recommended level) the library compiles in about half the time, and the batch kernel for
  # Highway's static target only (one instruction set instead of four: 18 s against 221 s for that file under the
  # sanitizers). The Release build keeps every target and checks each one's bits against simulate().
  target_compile_options(deltatune_core PRIVATE -O1)
  set_property(SOURCE ${CMAKE_CURRENT_SOURCE_DIR}/src/sim/batch_kernel.cpp APPEND PROPERTY COMPILE_DEFINITIONS
               HWY_COMPILE_ONLY_STATIC=1)
endif()
# batch_kernel.cpp includes itself once per Highway target (HWY_TARGET_INCLUDE "sim/batch_kernel.cpp").
target_include_directories(deltatune_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
add_library(deltatune::core ALIAS deltatune_core)
if(MPI_CXX_FOUND)
  # Only src/parallel/cluster.cpp includes mpi.h; without MPI the same file builds the one-process Cluster.
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/parallel/cluster.cpp PROPERTIES COMPILE_DEFINITIONS DELTATUNE_HAVE_MPI)
  target_link_libraries(deltatune_core PRIVATE MPI::MPI_CXX)
  message(STATUS "deltatune: MPI back-end on (${MPIEXEC_EXECUTABLE})")
else()
  message(STATUS "deltatune: MPI back-end off (no Open MPI found, or DELTATUNE_MPI=OFF): the MPI tests are skipped")
endif()
# Precompiled headers: Eigen, fmt and the standard library dominate the compile time of every file (2-core machines).
target_precompile_headers(deltatune_core PRIVATE <Eigen/Core> <Eigen/LU> <fmt/format.h> <string> <vector> <optional>)

# The timed runs of `deltatune bench` (src/timing/), a library of its own: only it links Google Benchmark, so the core
# library and its users (the Python module, an installed package) do not.
file(GLOB DELTATUNE_TIMING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/timing/*.cpp)
add_library(deltatune_timing STATIC ${DELTATUNE_TIMING_SOURCES})
target_link_libraries(deltatune_timing PUBLIC deltatune::core PRIVATE benchmark::benchmark)

add_executable(deltatune ${DELTATUNE_CLI_SOURCES})
target_link_libraries(deltatune PRIVATE deltatune::core deltatune_timing CLI11::CLI11 nlohmann_json::nlohmann_json)
# CLI11 and nlohmann/json are header-only and heavy: every subcommand file includes them (through cli_common.hpp).
target_precompile_headers(deltatune PRIVATE <CLI/CLI.hpp> <nlohmann/json.hpp> <Eigen/Core> <fmt/format.h> <string> <vector>)
if(DELTATUNE_SANITIZE)
  # The sanitized build checks the command line's behaviour, not its speed: its parse-and-print code at -O1
  # compiles in about half the time.
  target_compile_options(deltatune PRIVATE -O1)
endif()

# `cmake --install build --prefix P`: the headers, the static library, the CLI and a CMake package, so that another
# project's find_package(deltatune CONFIG REQUIRED) and target_link_libraries(... deltatune::core) work.
install(TARGETS deltatune_core EXPORT deltatuneTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS deltatune RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/deltatune DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT deltatuneTargets NAMESPACE deltatune:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/deltatune)
configure_package_config_file(cmake/deltatuneConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/deltatuneConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/deltatune)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/deltatuneConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/deltatuneConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/deltatuneConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/deltatune)

if(DELTATUNE_FUZZ)
  add_subdirectory(fuzz)
endif()
if(DELTATUNE_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
target_compile_definitions(deltatune PRIVATE DELTATUNE_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
if(MPI_CXX_FOUND)
  target_compile_definitions(deltatune PRIVATE DELTATUNE_MPIEXEC="${MPIEXEC_EXECUTABLE}")  # bench --scale starts it
endif()

# ---- Python module (python/, docs/python.md) ------------------------------------------------------------------------
# `import deltatune`: the library's jobs from Python, built with pybind11 when it is found (Debian pybind11-dev,
# python3-dev), off cleanly otherwise and in the sanitized and fuzzing builds (an instrumented module would need the
# sanitizer runtime preloaded into python3). From the build tree: PYTHONPATH=build/python python3 -c 'import deltatune'.
option(DELTATUNE_PYTHON "Build the Python module (pybind11) when pybind11 and the Python headers are found" ON)
set(DELTATUNE_PYTHON_BUILT OFF)
if(DELTATUNE_PYTHON AND NOT DELTATUNE_SANITIZE AND NOT DELTATUNE_FUZZ)
  # Debian's interpreter by default (the one python3-numpy and python3-pytest are for), not the first python3 on PATH
  # (a pyenv or virtualenv one may lack numpy): -DPython3_EXECUTABLE=... picks another.
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  set(PYBIND11_FINDPYTHON ON)
  find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
  if(Python3_FOUND)
    find_package(pybind11 CONFIG QUIET)
  endif()
  if(Python3_FOUND AND pybind11_FOUND)
    set(DELTATUNE_PYTHON_BUILT ON)
  endif()
endif()
if(DELTATUNE_PYTHON_BUILT)
  # The static library goes into a shared module: position-independent code, with calls between the library's own
  # functions still bound (and inlined) at compile time as in the executable (-fno-semantic-interposition).
  set_target_properties(deltatune_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_compile_options(deltatune_core PRIVATE -fno-semantic-interposition)
  pybind11_add_module(deltatune_python MODULE NO_EXTRAS ${CMAKE_CURRENT_SOURCE_DIR}/python/deltatune_py.cpp)
  target_link_libraries(deltatune_python PRIVATE deltatune::core)
  target_compile_definitions(deltatune_python PRIVATE DELTATUNE_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  # The package folder build/python/deltatune: the compiled _deltatune and __init__.py.
  set(DELTATUNE_PYTHON_PACKAGE_DIR ${CMAKE_CURRENT_BINARY_DIR}/python/deltatune)
  set_target_properties(deltatune_python PROPERTIES OUTPUT_NAME _deltatune
                        LIBRARY_OUTPUT_DIRECTORY ${DELTATUNE_PYTHON_PACKAGE_DIR})
  configure_file(${CMAKE_CURRENT_SOURCE_DIR}/python/deltatune/__init__.py ${DELTATUNE_PYTHON_PACKAGE_DIR}/__init__.py
                 COPYONLY)
  # `cmake --install build --prefix P` puts the package in P/lib/python3.X/site-packages (PYTHONPATH names it).
  set(DELTATUNE_PYTHON_INSTALL_DIR
      "${CMAKE_INSTALL_LIBDIR}/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages"
      CACHE STRING "Where `cmake --install` puts the deltatune Python package, relative to the prefix")
  install(TARGETS deltatune_python LIBRARY DESTINATION ${DELTATUNE_PYTHON_INSTALL_DIR}/deltatune)
  install(FILES python/deltatune/__init__.py DESTINATION ${DELTATUNE_PYTHON_INSTALL_DIR}/deltatune)
  message(STATUS "deltatune: Python module on (${Python3_EXECUTABLE}, pybind11 ${pybind11_VERSION})")
  if(DELTATUNE_TESTS)
    # tests/python (pytest) against the command line of this build, and the examples with a headless matplotlib.
    set(DELTATUNE_PYTHON_ENV "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR}/python" "DELTATUNE_CLI=$<TARGET_FILE:deltatune>"
        "DELTATUNE_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}" "MPLBACKEND=Agg" "PYTHONDONTWRITEBYTECODE=1")
    add_test(NAME "python: pytest tests/python (the module against the command line)"
             COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests/python)
    foreach(example gain_study fit_feedforward)
      add_test(NAME "python: examples/python/${example}.py runs as written"
               COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/examples/python/${example}.py
               WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    endforeach()
    set_tests_properties("python: pytest tests/python (the module against the command line)"
                         "python: examples/python/gain_study.py runs as written"
                         "python: examples/python/fit_feedforward.py runs as written"
                         PROPERTIES ENVIRONMENT "${DELTATUNE_PYTHON_ENV}" TIMEOUT 300)
  endif()
else()
  message(STATUS "deltatune: Python module off (DELTATUNE_PYTHON=OFF, a sanitized or fuzzing build, or no pybind11 / "
                 "Python headers found): the Python tests are skipped")
  if(DELTATUNE_TESTS)
    add_test(NAME "python: skipped (built without the Python module)"
             COMMAND sh -c "echo 'Python tests skipped: this build has no Python module (see cmake)'; exit 77")
    set_tests_properties("python: skipped (built without the Python module)" PROPERTIES SKIP_RETURN_CODE 77)
  endif()
endif()
# ---- end of the Python module ---------------------------------------------------------------------------------------
