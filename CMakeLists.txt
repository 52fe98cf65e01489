# crowdgail: physics-backed multi-agent navigation simulator and imitation learner.
# Modules depend one way: tools -> {learning, render} -> sim.
cmake_minimum_required(VERSION 3.25)
project(crowdgail VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# No FMA contraction: results must be bit-identical across builds and match
# CrowdNav's reference cases (see tests/data/crowdnav_reference/README.md).
add_compile_options(-Wall -Wextra -ffp-contract=off)

# CROWDGAIL_SANITIZE=ON: AddressSanitizer + UndefinedBehaviorSanitizer, every finding fatal
# (tools/test builds the suite this way in build-asan/, docs/reliability.md).
option(CROWDGAIL_SANITIZE "build with -fsanitize=address,undefined -fno-sanitize-recover=all" OFF)
if(CROWDGAIL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
endif()
# Glue code -- the test suites, the CLI's command files, the reproduce pipeline -- does little of
# the work (that is in sim/, learning/, render/), and most of a build's compile time: it compiles
# at -O1 in Release and -O0 in the sanitizer build (clang at -O1 with the sanitizers takes three
# times as long as at -O0 on a test file). Floating point is the same at every -O level here (no
# fast-math, -ffp-contract=off), so outputs are too; ASan finds more at -O0, not less.
set(CROWDGAIL_GLUE_OPT "")
if(CROWDGAIL_SANITIZE)
  set(CROWDGAIL_GLUE_OPT -O0)
elseif(CMAKE_BUILD_TYPE STREQUAL "Release")
  set(CROWDGAIL_GLUE_OPT -O1)
endif()
# lld (Debian's lld) links the ~40 executables, each holding the static libraries, in a fraction
# of GNU ld's time; GNU ld when it is not installed.
find_program(CROWDGAIL_LLD NAMES ld.lld)
if(CROWDGAIL_LLD)
  add_link_options(-fuse-ld=lld)
endif()
# Benchmarks are skipped in the sanitizer build (they are programs, not tests).
option(CROWDGAIL_BENCH "build the bench/ programs" ON)
# CROWDGAIL_FUZZ=ON (clang only): the libFuzzer targets of tests/fuzz/ (tools/fuzz builds them).
option(CROWDGAIL_FUZZ "build the libFuzzer targets in tests/fuzz (clang)" OFF)
if(CROWDGAIL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "CROWDGAIL_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)  # coverage for libFuzzer in every library
endif()

# Every dependency comes from Debian 12 packages (tools/setup installs them).
find_package(box2d 2.4 REQUIRED)          # libbox2d-dev
find_package(fcl 0.7 REQUIRED)            # libfcl-dev
find_package(Eigen3 3.4 REQUIRED NO_MODULE) # libeigen3-dev
find_package(CLI11 2 REQUIRED)            # libcli11-dev
find_package(doctest REQUIRED)            # doctest-dev
find_package(tomlplusplus 3 REQUIRED)     # libtomlplusplus-dev
find_package(nlohmann_json 3 REQUIRED)    # nlohmann-json3-dev (JSON reports)
# MPI (libopenmpi-dev, openmpi-bin): `mpirun -np N crowdgail ...` shares episodes and rollouts
# out over ranks (sim/util/ranks.h, docs/scaling.md). On when found; without it there is one rank.
set(MPI_CXX_SKIP_MPICXX ON)  # the C API only
find_package(MPI COMPONENTS CXX)
option(CROWDGAIL_MPI "build with MPI (OpenMPI)" ${MPI_CXX_FOUND})
if(CROWDGAIL_MPI AND NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "CROWDGAIL_MPI=ON but no MPI was found: install libopenmpi-dev openmpi-bin (tools/setup)")
endif()
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)        # libosmesa6-dev
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng16)         # libpng-dev
pkg_check_modules(ISAL REQUIRED IMPORTED_TARGET libisal)           # libisal-dev (igzip: frame PNGs)
pkg_check_modules(FREETYPE REQUIRED IMPORTED_TARGET freetype2)   # libfreetype-dev
pkg_check_modules(AV REQUIRED IMPORTED_TARGET libavcodec libavformat libavutil libswscale) # FFmpeg

# The Python module (tools/python/, docs/python.md): on when pybind11-dev and Debian's python3-dev
# are found; not in sanitizer or fuzz builds (an instrumented extension needs an instrumented
# interpreter).
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)  # Debian's, which has python3-numpy (not a pyenv shim)
endif()
find_package(Python 3 QUIET COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG QUIET)  # pybind11-dev
set(_cg_python_default OFF)
if(Python_FOUND AND pybind11_FOUND AND NOT CROWDGAIL_SANITIZE AND NOT CROWDGAIL_FUZZ)
  set(_cg_python_default ON)
endif()
option(CROWDGAIL_PYTHON "build the Python module into build/python (pybind11)" ${_cg_python_default})

set(CROWDGAIL_SCENES_DIR "${CMAKE_SOURCE_DIR}/scenes")
set(CROWDGAIL_ASSETS_DIR "${CMAKE_SOURCE_DIR}/assets")

add_subdirectory(sim)
add_subdirectory(learning)
add_subdirectory(render)
add_subdirectory(tools)
if(CROWDGAIL_BENCH)
  add_subdirectory(bench)
endif()

enable_testing()
add_subdirectory(tests)
