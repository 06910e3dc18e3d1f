# PRT baker and renderer: Clustered Principal Components for Precomputed Radiance Transfer
# (Sloan, Hall, Hart, Snyder, SIGGRAPH 2003).
cmake_minimum_required(VERSION 3.22)
project(prt VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
include(GNUInstallDirs)  # the install layout (cmake/install.cmake) the targets' paths name
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(PRT_WERROR "Treat warnings in the project's own code as errors" ON)
option(PRT_BUILD_TESTS "Build the GoogleTest suite" ON)
set(PRT_SANITIZE "" CACHE STRING
  "Sanitizers for every target, as -fsanitize takes them (e.g. address,undefined); empty: none")
option(PRT_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang)" OFF)

# Sanitizers instrument the whole build (the project's libraries, tests and tools alike), so that
# the test suite runs under them unchanged (scripts/test.sh: the second build). UBSan's findings
# abort instead of printing and going on, so that a test with undefined behaviour fails.
if(PRT_SANITIZE)
  add_compile_options(-fsanitize=${PRT_SANITIZE} -fno-omit-frame-pointer
    -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${PRT_SANITIZE})
endif()
if(PRT_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "PRT_FUZZ needs clang (libFuzzer); configure with CXX=clang++ CC=clang")
endif()

# Warnings apply to our targets only (imported targets' headers are SYSTEM includes).
add_library(prt_warnings INTERFACE)
target_compile_options(prt_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
  -Wno-sign-conversion $<$<BOOL:${PRT_WERROR}>:-Werror>)

# ---- Dependencies: the real libraries, as imported targets ----
find_package(Eigen3 3.3 REQUIRED NO_MODULE)            # Eigen3::Eigen
find_package(OpenMesh REQUIRED)                        # OpenMeshCore, OpenMeshTools
find_package(embree 3 REQUIRED)                        # embree
find_package(OpenCL REQUIRED)                          # OpenCL::OpenCL (ICD loader)
find_package(OpenCLHeaders REQUIRED)                   # OpenCL::Headers
find_package(OpenCLHeadersCpp REQUIRED)                # OpenCL::HeadersCpp (opencl.hpp)
find_package(OpenEXR 3 REQUIRED)                       # OpenEXR::OpenEXR
find_package(glfw3 3.3 REQUIRED)                       # glfw
find_package(OpenGL REQUIRED COMPONENTS OpenGL)        # OpenGL::GL
find_package(CLI11 REQUIRED)                           # CLI11::CLI11
find_package(nlohmann_json 3 REQUIRED)                 # nlohmann_json::nlohmann_json
find_package(TinyGLTF 2.7 REQUIRED CONFIG)             # TinyGLTF::TinyGLTF (its include dir only)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)                            # ZLIB::ZLIB (crc32 checksums)
find_package(PkgConfig REQUIRED)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)    # PkgConfig::STB (stb_image for .hdr)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy) # PkgConfig::EPOXY (GL function loading)
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui) # PkgConfig::IMGUI (the viewer's panel)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo) # PkgConfig::CAIRO (the charts: host/io/plot.cpp)

# The distributed bake (`mpirun -n N prt bake`, host/dist/, docs/scale.md): built when an MPI
# library is found (Open MPI from Debian: libopenmpi-dev, openmpi-bin), unless PRT_MPI is
# turned off; without it `prt bake` refuses to run under mpirun and tests/dist's mpirun tests
# are not registered.
find_package(MPI COMPONENTS C)                         # MPI::MPI_C
if(MPI_C_FOUND)
  option(PRT_MPI "Build the distributed bake on MPI (host/dist)" ON)
else()
  option(PRT_MPI "Build the distributed bake on MPI (host/dist)" OFF)
endif()
if(PRT_MPI AND NOT MPI_C_FOUND)
  message(FATAL_ERROR "PRT_MPI needs an MPI library (libopenmpi-dev, openmpi-bin)")
endif()
if(PRT_MPI)
  message(STATUS "PRT_MPI: on (MPI ${MPI_C_VERSION}): `mpirun -n N prt bake` shares the bake, "
    "tests/dist runs it")
else()
  message(STATUS "PRT_MPI: off (no MPI library found, or -DPRT_MPI=OFF): prt bake runs in one "
    "process; the mpirun tests of tests/dist are not registered")
endif()

add_subdirectory(kernels)
add_subdirectory(host)
add_subdirectory(render)
add_subdirectory(meshes)
include(cmake/install.cmake)

# The Python module `prt` (python/, docs/python.md): built when pybind11 and Python are found,
# unless PRT_BUILD_PYTHON is turned off. The static libraries it links are position-independent
# (CMAKE_POSITION_INDEPENDENT_CODE above). It is built for the system Python, the one
# scripts/install-deps.sh gives NumPy and pytest (python3-numpy, python3-pytest), when there is
# one; -DPython3_EXECUTABLE=... picks another.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
if(Python3_FOUND)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 2.10 CONFIG)
endif()
# A sanitizer build leaves it out: an instrumented module cannot be loaded by an uninstrumented
# interpreter (the sanitizer's runtime must come first).
if(Python3_FOUND AND pybind11_FOUND AND NOT PRT_SANITIZE)
  option(PRT_BUILD_PYTHON "Build the Python module prt (pybind11)" ON)
else()
  option(PRT_BUILD_PYTHON "Build the Python module prt (pybind11)" OFF)
endif()
if(PRT_BUILD_PYTHON)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "PRT_BUILD_PYTHON needs pybind11 (pybind11-dev) and python3-dev")
  endif()
  add_subdirectory(python)
endif()

# Fuzzing: the libraries that hold the readers carry libFuzzer's coverage instrumentation, and
# only they (instrumenting the math core too would slow the sanitizer run of the suite many
# times over); the fuzz targets link its driver (-fsanitize=fuzzer, tests/fuzz/CMakeLists.txt).
if(PRT_FUZZ)
  foreach(library prt_mesh prt_io prt_lighting)
    target_compile_options(${library} PRIVATE -fsanitize=fuzzer-no-link)
  endforeach()
endif()

if(PRT_BUILD_TESTS)
  find_package(GTest REQUIRED)                         # GTest::gtest, GTest::gtest_main
  enable_testing()
  add_subdirectory(tests)
endif()
