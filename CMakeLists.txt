cmake_minimum_required(VERSION 3.25)
project(spiral VERSION 0.1.0 LANGUAGES CXX)

# Spiral: low-thrust trajectory optimization by differential dynamic programming
# (J. D. Aziz, 2018, ch. 3-7) with a basin-hopping search and an SQLite archive.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(SPIRAL_NATIVE "Tune for this machine's CPU (-march=native)" OFF)
option(SPIRAL_TESTS "Build the Catch2 tests" ON)
option(SPIRAL_BENCH "Build the benchmarks" ON)
option(SPIRAL_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(SPIRAL_FUZZ "Build the libFuzzer targets of tests/fuzz (clang only)" OFF)

if(SPIRAL_NATIVE)
  add_compile_options(-march=native)
endif()
if(SPIRAL_SANITIZE)
  # UB is fatal (-fno-sanitize-recover), so a UBSan report fails the test.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined)
endif()
if(SPIRAL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SPIRAL_FUZZ needs clang (libFuzzer): configure with the 'fuzz' preset "
                        "or -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Everything instrumented for coverage and checked by ASan/UBSan (UB fatal); the
  # fuzz targets alone link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(TBB REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ERFA REQUIRED IMPORTED_TARGET erfa)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)

# ddp/: the solver. Depends on Eigen and OpenMP only; knows no astrodynamics.
file(GLOB SPIRAL_DDP_SRC CONFIGURE_DEPENDS ddp/src/*.cpp)
add_library(spiral_ddp ${SPIRAL_DDP_SRC})
target_include_directories(spiral_ddp PUBLIC ddp/include)
target_link_libraries(spiral_ddp PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX)

# problems/: integrators, dynamics, ephemerides, units, configs, problem builders.
file(GLOB_RECURSE SPIRAL_PROBLEMS_SRC CONFIGURE_DEPENDS problems/src/*.cpp)
add_library(spiral_problems ${SPIRAL_PROBLEMS_SRC})
target_include_directories(spiral_problems PUBLIC problems/include)
target_link_libraries(spiral_problems PUBLIC spiral_ddp PkgConfig::ERFA PkgConfig::TOMLPP
                      nlohmann_json::nlohmann_json fmt::fmt)

# archive/: SQLite storage of solutions. Knows solutions, not solvers.
file(GLOB SPIRAL_ARCHIVE_SRC CONFIGURE_DEPENDS archive/src/*.cpp)
if(SPIRAL_ARCHIVE_SRC)
  add_library(spiral_archive ${SPIRAL_ARCHIVE_SRC})
  target_include_directories(spiral_archive PUBLIC archive/include)
  target_link_libraries(spiral_archive PUBLIC SQLite::SQLite3 nlohmann_json::nlohmann_json fmt::fmt)
endif()

# mbh/: monotonic basin hopping over a problem interface.
file(GLOB SPIRAL_MBH_SRC CONFIGURE_DEPENDS mbh/src/*.cpp)
if(SPIRAL_MBH_SRC)
  add_library(spiral_mbh ${SPIRAL_MBH_SRC})
  target_include_directories(spiral_mbh PUBLIC mbh/include)
  target_link_libraries(spiral_mbh PUBLIC spiral_ddp TBB::tbb Boost::boost)
endif()

# mbh/islands/: the island model's message transport, over MPI when the build finds
# it (Debian's libopenmpi-dev; SPIRAL_MPI=OFF builds without), else one rank.
option(SPIRAL_MPI "Build the MPI islands when MPI is found" ON)
if(SPIRAL_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # the C API from C++; not the removed C++ bindings
  find_package(MPI COMPONENTS CXX)
endif()
add_library(spiral_islands mbh/islands/src/transport.cpp)
target_include_directories(spiral_islands PUBLIC mbh/islands/include)
if(SPIRAL_MPI AND MPI_CXX_FOUND)
  target_link_libraries(spiral_islands PRIVATE MPI::MPI_CXX)
  target_compile_definitions(spiral_islands PRIVATE SPIRAL_HAVE_MPI)
  set(SPIRAL_HAVE_MPI ON)
else()
  set(SPIRAL_HAVE_MPI OFF)
endif()

# mbh/search/: the date search's hop (DDP solve, re-solve, feasibility criteria) on
# mbh, the rendezvous problems and the archive's tickets.
file(GLOB SPIRAL_SEARCH_SRC CONFIGURE_DEPENDS mbh/search/src/*.cpp)
add_library(spiral_search ${SPIRAL_SEARCH_SRC})
target_include_directories(spiral_search PUBLIC mbh/search/include)
target_link_libraries(spiral_search PUBLIC spiral_mbh spiral_problems spiral_archive fmt::fmt)

# tools/: the spiral program wires everything together.
file(GLOB SPIRAL_TOOL_SRC CONFIGURE_DEPENDS tools/spiral/*.cpp)
add_executable(spiral ${SPIRAL_TOOL_SRC})
target_link_libraries(spiral PRIVATE spiral_problems CLI11::CLI11 fmt::fmt)
if(TARGET spiral_archive)
  target_link_libraries(spiral PRIVATE spiral_archive)
endif()
if(TARGET spiral_mbh)
  target_link_libraries(spiral PRIVATE spiral_mbh spiral_search spiral_islands)
endif()

if(SPIRAL_BENCH)
  file(GLOB SPIRAL_BENCH_SRC CONFIGURE_DEPENDS tools/bench/*.cpp)
  foreach(src ${SPIRAL_BENCH_SRC})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE spiral_problems fmt::fmt)
    if(TARGET spiral_archive)
      target_link_libraries(${name} PRIVATE spiral_archive)
    endif()
    target_compile_definitions(${name} PRIVATE SPIRAL_SOURCE_DIR_BENCH="${CMAKE_SOURCE_DIR}")
  endforeach()
  if(TARGET bench_archive)
    target_link_libraries(bench_archive PRIVATE spiral_search spiral_islands)  # its mpirun mode
  endif()
endif()

if(SPIRAL_TESTS)
  enable_testing()
  find_package(Catch2 2 REQUIRED)
  include(Catch)
  file(GLOB SPIRAL_TEST_SRC CONFIGURE_DEPENDS tests/*_test.cpp)
  add_executable(spiral_tests tests/main.cpp ${SPIRAL_TEST_SRC})
  target_include_directories(spiral_tests PRIVATE tests)
  target_link_libraries(spiral_tests PRIVATE spiral_problems Catch2::Catch2)
  if(TARGET spiral_archive)
    target_link_libraries(spiral_tests PRIVATE spiral_archive)
  endif()
  if(TARGET spiral_mbh)
    target_link_libraries(spiral_tests PRIVATE spiral_mbh spiral_search spiral_islands)
  endif()
  target_compile_definitions(spiral_tests PRIVATE
    SPIRAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}" SPIRAL_BINARY="$<TARGET_FILE:spiral>")
  add_dependencies(spiral_tests spiral)
  # OMP_WAIT_POLICY is read when libgomp loads: the tests' solves must not spin
  # (the spiral program sets it itself; see tools/spiral/main.cpp).
  catch_discover_tests(spiral_tests PROPERTIES TIMEOUT 900 ENVIRONMENT OMP_WAIT_POLICY=PASSIVE)
  # The plot scripts on synthetic solutions and archives (Debian's python3-matplotlib).
  add_test(NAME plot_selftest COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tools/plot/selftest.py)
  set_tests_properties(plot_selftest PROPERTIES TIMEOUT 300)
  # The layers of problems/ (README, "Layout"): no layer includes one above it; and the
  # check finds an upward include in a synthetic tree.
  add_test(NAME layers COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tools/check_layers.py)
  add_test(NAME layers_self_test COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tools/check_layers.py --self-test)
  # The robustness benchmark's CI version: the reference cases with the library
  # defaults; fails if one does not converge or does not pass `spiral verify`.
  add_test(NAME robustness_smoke
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tools/bench/robustness.py --smoke
                   --spiral $<TARGET_FILE:spiral> --out ${CMAKE_BINARY_DIR}/robustness_smoke)
  set_tests_properties(robustness_smoke PROPERTIES TIMEOUT 300)
  # The many-revolution cold-start benchmark's CI version: four generated transfers with
  # no [solver] table; fails if one does not converge or does not pass `spiral verify`.
  add_test(NAME manyrev_robustness_smoke
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tools/bench/manyrev_robustness.py --smoke
                   --spiral $<TARGET_FILE:spiral> --out ${CMAKE_BINARY_DIR}/manyrev_robustness_smoke)
  set_tests_properties(manyrev_robustness_smoke PROPERTIES TIMEOUT 300)
  add_test(NAME manyrev_robustness_smoke_can_fail
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tools/bench/manyrev_robustness.py --smoke
                   --spiral /bin/false --out ${CMAKE_BINARY_DIR}/manyrev_robustness_smoke_fail)
  set_tests_properties(manyrev_robustness_smoke_can_fail PROPERTIES TIMEOUT 60 WILL_FAIL TRUE)
  # The MPI islands through mpirun -np 2 on loopback (tests/islands_test.py).
  if(SPIRAL_HAVE_MPI AND MPIEXEC_EXECUTABLE)
    add_test(NAME islands_mpirun
             COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tests/islands_test.py --spiral $<TARGET_FILE:spiral>
                     --mpirun ${MPIEXEC_EXECUTABLE} --source ${CMAKE_SOURCE_DIR} --out ${CMAKE_BINARY_DIR}/islands_test)
    set_tests_properties(islands_mpirun PROPERTIES TIMEOUT 900)
  endif()
  # ... and it can fail: with a solver that never converges (/bin/false) it exits 1.
  add_test(NAME robustness_smoke_can_fail
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/tools/bench/robustness.py --smoke
                   --spiral /bin/false --out ${CMAKE_BINARY_DIR}/robustness_smoke_fail)
  set_tests_properties(robustness_smoke_can_fail PROPERTIES TIMEOUT 60 WILL_FAIL TRUE)
endif()

if(SPIRAL_FUZZ)
  # libFuzzer targets (README, "Sanitizers and fuzzing"); seed corpora in tests/fuzz/corpus.
  foreach(name fuzz_config fuzz_solution)
    add_executable(${name} tests/fuzz/${name}.cpp)
    target_link_libraries(${name} PRIVATE spiral_problems)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()

message(STATUS "Spiral ${PROJECT_VERSION}: ${CMAKE_BUILD_TYPE}, native=${SPIRAL_NATIVE}, "
               "tests=${SPIRAL_TESTS}, bench=${SPIRAL_BENCH}, sanitize=${SPIRAL_SANITIZE}, fuzz=${SPIRAL_FUZZ}, "
               "MPI=${SPIRAL_HAVE_MPI}, "
               "OpenMP ${OpenMP_CXX_VERSION}, TBB ${TBB_VERSION}, Eigen ${Eigen3_VERSION}")
