# A separate project that uses an installed deltatune (the README's example): ctest configures, builds and runs it
# against `cmake --install` of this build (tests/consumer/run.sh).
cmake_minimum_required(VERSION 3.25)
project(deltatune_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(deltatune 0.1 CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE deltatune::core)
