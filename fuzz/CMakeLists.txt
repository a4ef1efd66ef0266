# libFuzzer targets for the input readers (scripts/fuzz builds and runs them; fuzz/README.md).
# Built with clang into their own tree: the library sources the readers need are compiled once more with coverage
# instrumentation (-fsanitize=fuzzer-no-link) plus ASan and UBSan, and the command line is not built.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "DELTATUNE_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
endif()
set(DELTATUNE_FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
# The instrumented library: the modules the readers link against (whole folders, so new files join; the linker
# map shows which objects each target pulls in), without report/ and fit/'s Ceres-heavy identification, which no
# reader needs and which take most of the compile time. Eigen on plain malloc as for DELTATUNE_SANITIZE.
set(DELTATUNE_FUZZ_SOURCES ${PROJECT_SOURCE_DIR}/src/fit/log.cpp)
foreach(module base io robot trajectory control sim theorem falsify verdict tune parallel)
  file(GLOB module_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/${module}/*.cpp)
  list(APPEND DELTATUNE_FUZZ_SOURCES ${module_sources})
endforeach()
add_library(deltatune_fuzz_core STATIC ${DELTATUNE_FUZZ_SOURCES})
target_include_directories(deltatune_fuzz_core PUBLIC ${PROJECT_SOURCE_DIR}/include PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(deltatune_fuzz_core PUBLIC EIGEN_RUNTIME_NO_MALLOC EIGEN_MALLOC_ALREADY_ALIGNED=1)
target_compile_options(deltatune_fuzz_core PUBLIC ${DELTATUNE_FUZZ_FLAGS} -fsanitize=fuzzer-no-link)
target_link_libraries(deltatune_fuzz_core PUBLIC Eigen3::Eigen fmt::fmt yaml-cpp
                      PRIVATE NLopt::nlopt hwy::hwy)
# As the library itself (CMakeLists.txt): no contracted multiply-add, so the batched simulator matches the scalar one.
target_compile_options(deltatune_fuzz_core PRIVATE -ffp-contract=off)
target_precompile_headers(deltatune_fuzz_core PRIVATE <Eigen/Core> <Eigen/LU> <fmt/format.h> <string> <vector> <optional>)

add_custom_target(fuzz)
foreach(target problem gains tune_config bounds log)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE deltatune_fuzz_core)
  target_compile_definitions(fuzz_${target} PRIVATE DELTATUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_options(fuzz_${target} PRIVATE ${DELTATUNE_FUZZ_FLAGS} -fsanitize=fuzzer)
  add_dependencies(fuzz fuzz_${target})
endforeach()
