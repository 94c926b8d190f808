cmake_minimum_required(VERSION 3.20)
project(amortile LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(AMORTILE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(AMORTILE_TESTS "Build the test suite" ON)
option(AMORTILE_BENCH "Build the benchmarks" ON)
# The Python module (amortile._core, nanobind): AUTO builds it when a Python with nanobind is found
# (the project's .venv, made by .ci/install-deps); `pip install .` (scikit-build-core) builds only it.
set(AMORTILE_PYTHON_MODULE AUTO CACHE STRING "Build the Python module: ON, OFF or AUTO")
# The library goes into a Python extension module too.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# Warnings on. No FMA contraction: the CPU twins must round exactly as the kernels do
# (the kernels say #pragma OPENCL FP_CONTRACT OFF).
# -fopenmp-simd: `#pragma omp simd` loops only (no OpenMP runtime), e.g. min/max reductions that
# GCC vectorizes only when told that their order does not matter.
add_compile_options(-Wall -Wextra -ffp-contract=off -fopenmp-simd)
if(AMORTILE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Fuzzing (clang only): the libFuzzer harnesses of the file readers, nothing else; see .ci/fuzz.
option(AMORTILE_FUZZ "Build only the libFuzzer harnesses (needs clang)" OFF)
if(AMORTILE_FUZZ)
  find_package(ZLIB REQUIRED)
  find_package(nlohmann_json 3 REQUIRED)
  # -Wno-pass-failed: at -O1 clang does not vectorize the `omp simd` loops, and says so per loop.
  set(_fuzz_flags -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1
      -Wno-pass-failed)
  add_library(amortile_readers STATIC host/table.cpp host/large_array.cpp host/parse.cpp amort/camera_path.cpp raster/layout.cpp)
  target_include_directories(amortile_readers PUBLIC ${CMAKE_SOURCE_DIR})
  target_compile_options(amortile_readers PUBLIC ${_fuzz_flags} -fsanitize=fuzzer-no-link)
  target_link_libraries(amortile_readers PUBLIC ZLIB::ZLIB nlohmann_json::nlohmann_json)
  foreach(_f csv:f.csv gz:f.csv.gz npy:f.npy)
    string(REPLACE ":" ";" _f ${_f})
    list(GET _f 0 _name)
    list(GET _f 1 _source)
    add_executable(fuzz_${_name} tests/fuzz/fuzz_table.cpp)
    target_compile_definitions(fuzz_${_name} PRIVATE FUZZ_SOURCE="${_source}")
    target_link_libraries(fuzz_${_name} PRIVATE amortile_readers)
    target_link_options(fuzz_${_name} PRIVATE -fsanitize=fuzzer,address,undefined)
  endforeach()
  add_executable(fuzz_camera_path tests/fuzz/fuzz_camera_path.cpp)
  target_link_libraries(fuzz_camera_path PRIVATE amortile_readers)
  target_link_options(fuzz_camera_path PRIVATE -fsanitize=fuzzer,address,undefined)
  return()
endif()

find_package(OpenCL REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
# bookworm's OpenImageIO config lists /usr/include/opencv4, which exists only with libopencv-dev.
foreach(_p INTERFACE_INCLUDE_DIRECTORIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES)
  get_target_property(_d OpenImageIO::OpenImageIO ${_p})
  if(_d)
    list(FILTER _d EXCLUDE REGEX "opencv4")
    set_target_properties(OpenImageIO::OpenImageIO PROPERTIES ${_p} "${_d}")
  endif()
endforeach()
find_package(glm CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

# Kernels are real .cl files, embedded at build time as raw string literals (cmake/embed.cmake).
file(GLOB AMORTILE_KERNELS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/kernels/*.cl ${CMAKE_SOURCE_DIR}/kernels/*.h)
set(AMORTILE_EMBEDDED ${CMAKE_BINARY_DIR}/generated/embedded_kernels.cpp)
string(REPLACE ";" "|" AMORTILE_KERNEL_LIST "${AMORTILE_KERNELS}")
add_custom_command(
  OUTPUT ${AMORTILE_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${AMORTILE_EMBEDDED} "-DFILES=${AMORTILE_KERNEL_LIST}" -P ${CMAKE_SOURCE_DIR}/cmake/embed.cmake
  DEPENDS ${AMORTILE_KERNELS} ${CMAKE_SOURCE_DIR}/cmake/embed.cmake
  COMMENT "Embedding OpenCL kernels" VERBATIM)

# The library, floor to top: host/ (runtime, readers, writers), raster/, amort/, api/ (option text ->
# render description, sessions and views: what every front end calls). The front ends (frontends/:
# command line, batch, server) sit above it and nothing in the library includes them.
file(GLOB AMORTILE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_SOURCE_DIR}/host/*.cpp ${CMAKE_SOURCE_DIR}/raster/*.cpp ${CMAKE_SOURCE_DIR}/amort/*.cpp
  ${CMAKE_SOURCE_DIR}/api/*.cpp)
add_library(amortile_core STATIC ${AMORTILE_SOURCES} ${AMORTILE_EMBEDDED})
target_include_directories(amortile_core PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_definitions(amortile_core PUBLIC
  CL_HPP_TARGET_OPENCL_VERSION=120 CL_HPP_MINIMUM_OPENCL_VERSION=120 CL_HPP_ENABLE_EXCEPTIONS
  AMORTILE_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# libjpeg-turbo for the server's moving frames (Debian's libturbojpeg0-dev).
find_package(PkgConfig REQUIRED)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
target_link_libraries(amortile_core PUBLIC OpenCL::OpenCL OpenImageIO::OpenImageIO glm::glm ZLIB::ZLIB
  nlohmann_json::nlohmann_json PkgConfig::TURBOJPEG)

# The server: HTTP and WebSocket in one library, Boost.Beast (Debian's libboost-dev 1.74, header-only
# with Boost.Asio): explicit control of asynchronous writes, which latest-frame-wins sending needs
# (websocketpp 0.8 does not build as C++20; Debian's cpp-httplib 0.11 has no WebSocket). The page is
# embedded at build time as the kernels are.
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)
file(GLOB AMORTILE_WEB CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/frontends/web/*.html)
set(AMORTILE_WEB_EMBEDDED ${CMAKE_BINARY_DIR}/generated/embedded_web.cpp)
string(REPLACE ";" "|" AMORTILE_WEB_LIST "${AMORTILE_WEB}")
add_custom_command(
  OUTPUT ${AMORTILE_WEB_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DOUT=${AMORTILE_WEB_EMBEDDED} "-DFILES=${AMORTILE_WEB_LIST}" -DFUNC=embedded_web
          -DDELIM=WEBSRC -P ${CMAKE_SOURCE_DIR}/cmake/embed.cmake
  DEPENDS ${AMORTILE_WEB} ${CMAKE_SOURCE_DIR}/cmake/embed.cmake
  COMMENT "Embedding the web page" VERBATIM)
file(GLOB AMORTILE_FRONTENDS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/frontends/*.cpp)
# MPI (Debian's Open MPI, libopenmpi-dev): `mpirun -n N amortile render ...` splits the table between
# the ranks (frontends/mpi.cpp). AUTO builds it where CMake finds MPI; without it the program is the
# same but for that file.
set(AMORTILE_MPI AUTO CACHE STRING "Build the MPI front end: ON, OFF or AUTO")
if(NOT AMORTILE_MPI STREQUAL "OFF")
  if(AMORTILE_MPI STREQUAL "ON")
    find_package(MPI REQUIRED COMPONENTS CXX)
  else()
    find_package(MPI COMPONENTS CXX)
  endif()
endif()
if(NOT MPI_CXX_FOUND)
  list(FILTER AMORTILE_FRONTENDS EXCLUDE REGEX "/frontends/mpi\\.cpp$")
  if(NOT AMORTILE_MPI STREQUAL "OFF")
    message(STATUS "No MPI: `amortile` is built without its MPI front end (apt-get install libopenmpi-dev openmpi-bin)")
  endif()
endif()
add_executable(amortile ${AMORTILE_FRONTENDS} ${AMORTILE_WEB_EMBEDDED})
target_link_libraries(amortile PRIVATE Boost::headers Threads::Threads)
target_link_libraries(amortile PRIVATE amortile_core)
if(MPI_CXX_FOUND)
  # The C API only (OMPI_SKIP_MPICXX: not Open MPI's deprecated C++ bindings).
  target_compile_definitions(amortile PRIVATE AMORTILE_WITH_MPI OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
  target_link_libraries(amortile PRIVATE MPI::MPI_CXX)
endif()

if(AMORTILE_BENCH)
  file(GLOB AMORTILE_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cpp)
  foreach(_b ${AMORTILE_BENCH_SOURCES})
    get_filename_component(_n ${_b} NAME_WE)
    add_executable(${_n} ${_b})
    target_link_libraries(${_n} PRIVATE amortile_core)
  endforeach()
endif()

# The Python module: built into ${CMAKE_BINARY_DIR}/python/amortile beside a copy of the package's
# Python files (PYTHONPATH=build/python for the tests); `pip install .` installs it into the wheel.
if(SKBUILD)
  set(AMORTILE_PYTHON_MODULE ON)
  find_package(Python 3.8 COMPONENTS Interpreter Development.Module REQUIRED)
elseif(NOT AMORTILE_PYTHON_MODULE STREQUAL "OFF" AND EXISTS ${CMAKE_SOURCE_DIR}/.venv/bin/python)
  set(Python_EXECUTABLE ${CMAKE_SOURCE_DIR}/.venv/bin/python)
  find_package(Python 3.8 COMPONENTS Interpreter Development.Module)
endif()
if(Python_FOUND AND NOT AMORTILE_PYTHON_MODULE STREQUAL "OFF")
  execute_process(COMMAND ${Python_EXECUTABLE} -m nanobind --cmake_dir OUTPUT_STRIP_TRAILING_WHITESPACE
                  OUTPUT_VARIABLE nanobind_ROOT RESULT_VARIABLE _nb_rc ERROR_QUIET)
  if(_nb_rc EQUAL 0)
    find_package(nanobind CONFIG)
  endif()
endif()
if(nanobind_FOUND)
  nanobind_add_module(_core NB_STATIC python/_core.cpp)
  target_link_libraries(_core PRIVATE amortile_core)
  if(SKBUILD)
    install(TARGETS _core LIBRARY DESTINATION amortile COMPONENT python)
  else()
    set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/amortile)
    file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/python/amortile)
    file(GLOB AMORTILE_PY CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/python/amortile/*.py)
    foreach(_p ${AMORTILE_PY})
      get_filename_component(_n ${_p} NAME)
      file(CREATE_LINK ${_p} ${CMAKE_BINARY_DIR}/python/amortile/${_n} SYMBOLIC)   # edits show at once
    endforeach()
  endif()
elseif(AMORTILE_PYTHON_MODULE STREQUAL "ON")
  message(FATAL_ERROR "AMORTILE_PYTHON_MODULE=ON but no Python with nanobind was found")
else()
  message(STATUS "No Python with nanobind: the Python module is not built (.ci/install-deps makes .venv)")
endif()

if(AMORTILE_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB AMORTILE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/*.cpp)
  add_executable(amortile_tests ${AMORTILE_TEST_SOURCES})
  target_link_libraries(amortile_tests PRIVATE amortile_core GTest::gtest)
  target_compile_definitions(amortile_tests PRIVATE
    AMORTILE_BIN="$<TARGET_FILE:amortile>" AMORTILE_BUILD_DIR="${CMAKE_BINARY_DIR}")
  add_dependencies(amortile_tests amortile)
  # Every GoogleTest case is a ctest test of its own (ctest -j2, -R, the per-test report), listed when
  # ctest starts. A process per case costs 0.4-0.8 s here (the OpenCL context, kernels from the PoCL
  # cache in the build folder); within a case one context serves every check. `amortile_tests` run
  # by hand is the whole suite in one process (the sanitizer build in .ci/run runs it so).
  include(GoogleTest)
  gtest_discover_tests(amortile_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;AMORTILE_DEVICE=")
  # The server end to end: protocol tests with a WebSocket client, and the page in Debian's headless
  # chromium through Playwright (both in pytest, from .venv: .ci/install-deps makes it).
  set(AMORTILE_PYTHON ${CMAKE_SOURCE_DIR}/.venv/bin/python)
  if(EXISTS ${AMORTILE_PYTHON})
    foreach(_t serve browser)
      add_test(NAME ${_t}_tests COMMAND ${AMORTILE_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/${_t}
               WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
      set_tests_properties(${_t}_tests PROPERTIES
        ENVIRONMENT "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;AMORTILE_DEVICE=;AMORTILE=$<TARGET_FILE:amortile>")
    endforeach()
  else()
    message(WARNING "no ${AMORTILE_PYTHON}: the server's pytest and browser tests are not registered; run .ci/install-deps")
  endif()
  # MPI end to end (tests/mpi): `mpirun -n 1|2|4 amortile render` against one process, bit for bit,
  # and ranks that fail. Root is allowed (CI runs as root); more ranks than cores (--oversubscribe).
  if(MPI_CXX_FOUND AND EXISTS ${AMORTILE_PYTHON})
    add_test(NAME mpi_tests COMMAND ${AMORTILE_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/mpi
             WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
    set_tests_properties(mpi_tests PROPERTIES
      ENVIRONMENT "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;AMORTILE_DEVICE=;AMORTILE=$<TARGET_FILE:amortile>;MPIEXEC=${MPIEXEC_EXECUTABLE};OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
  endif()
  # The Python module's tests, on the module built here (Datashader comparisons where it is installed).
  if(TARGET _core)
    add_test(NAME python_tests COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_SOURCE_DIR}/tests/python
             WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
    set_tests_properties(python_tests PROPERTIES
      ENVIRONMENT "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache;AMORTILE_DEVICE=;PYTHONPATH=${CMAKE_BINARY_DIR}/python;AMORTILE=$<TARGET_FILE:amortile>")
  endif()
endif()
