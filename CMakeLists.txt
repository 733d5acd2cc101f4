cmake_minimum_required(VERSION 3.18)
project(sinew VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SINEW_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SINEW_BUILD_BENCH "Build the benchmarks" ON)
option(SINEW_FUZZ "Build libFuzzer targets (needs clang)" OFF)
# Sanitizers for every target, e.g. -DSINEW_SANITIZE=address,undefined in a build tree of its own
# (scripts/sanitize.sh uses build-asan/). Undefined behaviour aborts, so a test that meets it fails.
set(SINEW_SANITIZE "" CACHE STRING "comma-separated -fsanitize= list (empty: none)")
if(SINEW_SANITIZE)
  add_compile_options(-fsanitize=${SINEW_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${SINEW_SANITIZE})
  if(SINEW_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
  if(SINEW_SANITIZE MATCHES "address")
    # Under ASan Eigen stops trusting malloc's 16-byte alignment and offsets its blocks by hand,
    # while Debian's (uninstrumented) Ceres keeps plain malloc: a matrix Ceres allocates and sinew
    # frees (ceres::GradientChecker::ProbeResults) is then freed at the wrong address. The
    # sanitizer's malloc is 16-byte aligned, so both sides keep malloc.
    add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
  endif()
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(Ceres REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d video videoio features2d highgui)
find_package(OpenEXR REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-sign-compare)
# Eigen's vectorised code paths; results must not depend on thread count, so no -ffast-math.
# x86-64-v2 (SSE4) matches how Debian builds Ceres. A wider target (x86-64-v3: AVX2, FMA) makes
# Eigen's GEMMs about twice as fast but changes Eigen's ABI against the packaged Ceres (a
# GradientChecker result freed by our code crashes), so it is for experiments only
# (docs/decisions.md).
set(SINEW_ARCH "x86-64-v2" CACHE STRING "target for -march (x86-64-v2; others are not ABI-safe with Debian's Ceres)")
if(NOT CMAKE_CXX_FLAGS MATCHES "-march")
  add_compile_options(-march=${SINEW_ARCH})
  if(NOT SINEW_ARCH STREQUAL "x86-64-v2")
    message(WARNING "SINEW_ARCH=${SINEW_ARCH}: Eigen's ABI differs from the packaged Ceres; tests may crash")
  endif()
endif()

# The Python module (python/) is built when pybind11 and Python 3's development files are found;
# the static libraries it links are then position-independent (docs/decisions.md).
option(SINEW_PYTHON "Build the sinew Python module when pybind11 is found" ON)
if(SINEW_PYTHON)
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)  # Debian's, which has numpy (not a pyenv one on PATH)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module)
  if(Python3_FOUND)
    find_package(pybind11 CONFIG QUIET)
  endif()
  if(Python3_FOUND AND pybind11_FOUND)
    set(CMAKE_POSITION_INDEPENDENT_CODE ON)
  endif()
endif()

set(SINEW_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")
set(SINEW_SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")

# One static library per folder; a folder may only use folders listed before it.
function(sinew_library name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
  if(srcs)
    add_library(${name} STATIC ${srcs})
    set(scope PUBLIC)
  else()
    add_library(${name} INTERFACE)  # folder not filled yet
    set(scope INTERFACE)
  endif()
  target_include_directories(${name} ${scope} ${SINEW_SOURCE_DIR})
  target_link_libraries(${name} ${scope} ${ARG_DEPS})
  target_compile_definitions(${name} ${scope} SINEW_DATA_DIR="${SINEW_DATA_DIR}"
                                              SINEW_VERSION="${PROJECT_VERSION}")
endfunction()

add_subdirectory(core)
add_subdirectory(calibration)
add_subdirectory(capture)
add_subdirectory(model)
add_subdirectory(solver)
add_subdirectory(review)
add_subdirectory(export)
add_subdirectory(synth)
add_subdirectory(character)
add_subdirectory(farm)
add_subdirectory(cli)
add_subdirectory(python)
if(SINEW_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SINEW_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
