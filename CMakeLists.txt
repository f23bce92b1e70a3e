cmake_minimum_required(VERSION 3.20)
project(gesturegru VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(GESTUREGRU_NATIVE "Compile everything for this machine's CPU (-march=native) instead of run-time kernel levels" OFF)
option(GESTUREGRU_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GESTUREGRU_OPENMP "Use OpenMP threads in Eigen and batch loops" ON)
option(GESTUREGRU_MPI "Data-parallel training and sharded prediction under mpirun (used when MPI is found)" ON)
option(GESTUREGRU_TESTS "Build the unit tests" ON)
option(GESTUREGRU_FUZZ "Build the libFuzzer targets of tools/fuzz (clang; adds ASan+UBSan), see docs/reliability.md" OFF)
option(GESTUREGRU_PYTHON "Build the Python module gesturegru (pybind11, NumPy; used when found), docs/python.md" ON)
set(GESTUREGRU_REALDATA_DIR "" CACHE PATH
    "Folder of real files written by other software (tests skip when empty)")

add_compile_options(-Wall -Wextra)
if(GESTUREGRU_NATIVE)
  add_compile_options(-march=native)
endif()
if(GESTUREGRU_SANITIZE)
  # UndefinedBehaviorSanitizer without its per-access null, object-size and pointer-overflow
  # checks: AddressSanitizer already reports the bad accesses they would (a null dereference is a
  # SEGV it reports, redzones catch out-of-bounds reads and writes), while instrumenting every
  # Eigen load and store costs about 40 % of the sanitizer build's compile time (docs/reliability.md).
  add_compile_options(-fsanitize=address,undefined -fno-sanitize=null,object-size,pointer-overflow
                      -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(GESTUREGRU_FUZZ)
  # Coverage instrumentation everywhere; only the fuzz targets link libFuzzer's main.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# The Python module (python/CMakeLists.txt) links the same static libraries as the executables, so
# they are compiled as position-independent code; the executables use the same objects, which is
# what makes the module's predictions those of `predict` bit for bit. Sanitized extension modules
# cannot be loaded by an unsanitized interpreter, so a sanitizer or fuzz build has no module.
set(GESTUREGRU_WITH_PYTHON OFF)
if(GESTUREGRU_PYTHON AND NOT GESTUREGRU_SANITIZE AND NOT GESTUREGRU_FUZZ)
  include(${PROJECT_SOURCE_DIR}/python/FindModuleDeps.cmake)
endif()
if(GESTUREGRU_WITH_PYTHON)
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
# src/nn/gemm.h calls Eigen 3.4's internal GEMM kernels (gebp_kernel, gemm_pack_lhs/rhs,
# general_matrix_matrix_product), which are not a stable interface: accept only 3.4.x.
if(NOT Eigen3_VERSION VERSION_GREATER_EQUAL 3.4 OR Eigen3_VERSION VERSION_GREATER_EQUAL 3.5)
  message(FATAL_ERROR "Eigen ${Eigen3_VERSION} found, but src/nn/gemm.h uses the internal GEMM interface of "
                      "Eigen 3.4.x; install Eigen 3.4 (Debian 12: libeigen3-dev) or adapt src/nn/gemm.h")
endif()
message(STATUS "Eigen ${Eigen3_VERSION} (3.4.x, as src/nn/gemm.h needs)")
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(FFTW3F REQUIRED IMPORTED_TARGET fftw3f)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libswresample libavutil)
if(GESTUREGRU_OPENMP)
  find_package(OpenMP REQUIRED)
endif()
# MPI (Debian: libopenmpi-dev, openmpi-bin): optional; without it every executable runs as one process.
set(GESTUREGRU_WITH_MPI OFF)
if(GESTUREGRU_MPI)
  set(MPI_CXX_SKIP_MPICXX TRUE)  # the C interface only (the C++ bindings are deprecated)
  find_package(MPI COMPONENTS CXX)
  if(MPI_CXX_FOUND)
    set(GESTUREGRU_WITH_MPI ON)
    message(STATUS "MPI ${MPI_CXX_VERSION}: data-parallel training under mpirun (docs/cluster.md)")
  else()
    message(STATUS "MPI not found: single-process build (install libopenmpi-dev for docs/cluster.md)")
  endif()
endif()

# One library per folder of src/ (headers in include/gesturegru/<module>/), and the modules each one
# may include and links: this table is the dependency direction. A module may include its own
# headers and those of the modules below it (transitively); the test Architecture.IncludesPointDown
# (cmake/check_includes.cmake) fails on any other `#include "gesturegru/<x>/..."` in src/<m> or
# include/gesturegru/<m>.
#   util <- nn (knows no file format)
#   util <- motion, audio (know no model) <- corpus
#   motion, audio <- render (stick-figure videos; knows no model)
#   nn, corpus <- metrics (window losses, kinematics, realism, report rendering; knows no checkpoint)
#   metrics <- config (the config registry and command line) <- model (the checkpoint file)
#   nn <- parallel (the ranks of a job; the only user of MPI)
#   model, parallel <- predict <- train (its whole-take validation predicts), evaluate, onnx
set(GESTUREGRU_MODULES util nn motion audio corpus metrics render config parallel model predict train evaluate onnx)
set(gesturegru_depends_util)
set(gesturegru_depends_nn util)
set(gesturegru_depends_motion util)
set(gesturegru_depends_audio util)
set(gesturegru_depends_corpus motion audio)
set(gesturegru_depends_metrics nn corpus)
set(gesturegru_depends_render motion audio)
set(gesturegru_depends_config metrics)
set(gesturegru_depends_parallel nn)
set(gesturegru_depends_model config)
set(gesturegru_depends_predict model parallel)
set(gesturegru_depends_train predict)
set(gesturegru_depends_evaluate predict)
set(gesturegru_depends_onnx predict)

# gesturegru_module(<name> <external targets>...): the library of src/<name>, linking the modules of
# its row above and the external targets.
function(gesturegru_module name)
  set(links ${ARGN})
  foreach(dep ${gesturegru_depends_${name}})
    list(APPEND links gesturegru_${dep})
  endforeach()
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/${name}/*.cpp)
  if(sources)
    add_library(gesturegru_${name} STATIC ${sources})
    target_include_directories(gesturegru_${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
    target_link_libraries(gesturegru_${name} PUBLIC ${links})
  else()
    add_library(gesturegru_${name} INTERFACE)
    target_include_directories(gesturegru_${name} INTERFACE ${PROJECT_SOURCE_DIR}/include)
    target_link_libraries(gesturegru_${name} INTERFACE ${links})
  endif()
endfunction()

# The modules `name` may include: itself and every module below it in the table.
function(gesturegru_allowed_modules name out)
  set(allowed ${name})
  foreach(dep ${gesturegru_depends_${name}})
    gesturegru_allowed_modules(${dep} below)
    list(APPEND allowed ${below})
  endforeach()
  list(REMOVE_DUPLICATES allowed)
  set(${out} ${allowed} PARENT_SCOPE)
endfunction()

set(GESTUREGRU_OMP_TARGET)
if(GESTUREGRU_OPENMP)
  set(GESTUREGRU_OMP_TARGET OpenMP::OpenMP_CXX)
endif()
gesturegru_module(util nlohmann_json::nlohmann_json)
gesturegru_module(nn Eigen3::Eigen ${GESTUREGRU_OMP_TARGET})
# The nn kernels (src/nn/kernels.h) for each x86-64 level, chosen at run time by CPU features: the
# default build runs its products at AVX2 or AVX-512 speed wherever it runs. Each level's object is
# linked partially with every symbol but its table made local, so that its AVX2 / AVX-512
# instantiations of Eigen and standard-library templates are never merged with the baseline's.
# A -DGESTUREGRU_NATIVE=ON build has one level, the module itself.
set(GESTUREGRU_KERNEL_LEVELS)
if(NOT GESTUREGRU_NATIVE AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(GESTUREGRU_KERNEL_LEVELS v2 v3 v4)
endif()
foreach(level ${GESTUREGRU_KERNEL_LEVELS})
  set(objects gesturegru_nn_kernels_${level})
  add_library(${objects} OBJECT src/nn/kernels_impl.cpp)
  # -fno-gnu-unique: function-local statics of inline functions (Eigen's cache sizes) as weak
  # symbols, which objcopy can make local (STB_GNU_UNIQUE ones stay global).
  target_compile_options(${objects} PRIVATE -march=x86-64-${level} -fvisibility=hidden -fvisibility-inlines-hidden)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${objects} PRIVATE -fno-gnu-unique)
  endif()
  target_compile_definitions(${objects} PRIVATE GESTUREGRU_KERNEL_LEVEL=${level})
  if(level STREQUAL "v4" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC 12 warns inside its own avx512fintrin.h (_mm512_undefined_ps as a pass-through operand of
    # the masked intrinsics that Eigen calls): a false positive in the compiler's header.
    target_compile_options(${objects} PRIVATE -Wno-maybe-uninitialized)
  endif()
  target_link_libraries(${objects} PRIVATE gesturegru_util Eigen3::Eigen ${GESTUREGRU_OMP_TARGET})
  set_target_properties(${objects} PROPERTIES UNITY_BUILD OFF)
  set(merged ${PROJECT_BINARY_DIR}/kernels/kernels_x86_64_${level}.o)
  add_custom_command(
    OUTPUT ${merged}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/kernels
    COMMAND ${CMAKE_LINKER} -r --force-group-allocation -o ${merged}.partial $<TARGET_OBJECTS:${objects}>
    COMMAND ${CMAKE_OBJCOPY} --keep-global-symbol=gesturegru_kernels_x86_64_${level} ${merged}.partial ${merged}
    DEPENDS $<TARGET_OBJECTS:${objects}> ${objects}
    COMMAND_EXPAND_LISTS VERBATIM
    COMMENT "Kernels for x86-64-${level}: one global symbol")
  set_source_files_properties(${merged} PROPERTIES EXTERNAL_OBJECT TRUE GENERATED TRUE)
  target_sources(gesturegru_nn PRIVATE ${merged})
endforeach()
if(GESTUREGRU_KERNEL_LEVELS)
  target_compile_definitions(gesturegru_nn PRIVATE GESTUREGRU_KERNEL_LEVELS=1)
  message(STATUS "nn kernels: x86-64 (SSE2) and ${GESTUREGRU_KERNEL_LEVELS}, chosen at run time")
endif()
if(GESTUREGRU_NATIVE)
  target_compile_definitions(gesturegru_nn PRIVATE GESTUREGRU_NATIVE_BUILD=1)
endif()
gesturegru_module(motion Eigen3::Eigen)
gesturegru_module(audio Eigen3::Eigen PkgConfig::SNDFILE PkgConfig::FFTW3F)
gesturegru_module(corpus)
gesturegru_module(metrics)
gesturegru_module(render PkgConfig::CAIRO PkgConfig::LIBAV)
gesturegru_module(config CLI11::CLI11)
target_compile_definitions(gesturegru_config PRIVATE GESTUREGRU_VERSION="${PROJECT_VERSION}")
gesturegru_module(parallel)
if(GESTUREGRU_WITH_MPI)
  target_link_libraries(gesturegru_parallel PRIVATE MPI::MPI_CXX)
  target_compile_definitions(gesturegru_parallel PRIVATE GESTUREGRU_WITH_MPI=1)
endif()
gesturegru_module(model)
gesturegru_module(predict)
gesturegru_module(train)
gesturegru_module(evaluate)
# ONNX export (export-model, docs/export.md): the protobuf wire format written directly, no new dependency.
gesturegru_module(onnx)
target_compile_definitions(gesturegru_onnx PRIVATE GESTUREGRU_VERSION="${PROJECT_VERSION}")
foreach(module ${GESTUREGRU_MODULES})
  if(NOT TARGET gesturegru_${module})
    message(FATAL_ERROR "module '${module}' of GESTUREGRU_MODULES has no gesturegru_module() call")
  endif()
endforeach()
# Unity builds (-DCMAKE_UNITY_BUILD=ON, as tools/test.sh builds): gesture_statistics.cpp
# instantiates Eigen's complex Schur square root and both SVDs, the slowest object of the build
# (about 2-3 CPU minutes under the sanitizers), so it compiles on its own, beside the rest of metrics.
set_source_files_properties(src/metrics/gesture_statistics.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
# The bfloat16 kernels are compiled for AVX512_BF16 (a target attribute on their functions, chosen
# at run time): kept out of the unity groups so that no other file's code shares that translation unit.
set_source_files_properties(src/nn/bf16_product.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
# The baseline kernels (anonymous-namespace functions with generic names) keep a translation unit of their own.
set_source_files_properties(src/nn/kernels_impl.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

add_library(gesturegru INTERFACE)
target_link_libraries(gesturegru INTERFACE gesturegru_train gesturegru_evaluate gesturegru_render gesturegru_onnx)

# Executables: src/cli/<name>.cpp and tools/<name>.cpp; underscores become dashes
# (src/cli/pretrain_motion.cpp -> pretrain-motion).
function(gesturegru_executables folder)
  file(GLOB mains CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/${folder}/*.cpp)
  foreach(main ${mains})
    get_filename_component(stem ${main} NAME_WE)
    string(REPLACE "_" "-" exe ${stem})
    add_executable(${exe} ${main})
    target_link_libraries(${exe} PRIVATE gesturegru)
    set_target_properties(${exe} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
    set_property(GLOBAL APPEND PROPERTY GESTUREGRU_EXECUTABLES ${exe})
  endforeach()
endfunction()
gesturegru_executables(src/cli)
gesturegru_executables(tools)
# The bench: tools/bench/ (harness, cases and the table-driven main; docs/nn.md, "Benchmark").
file(GLOB bench_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tools/bench/*.cpp)
add_executable(bench ${bench_sources})
target_link_libraries(bench PRIVATE gesturegru)
set_target_properties(bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set_property(GLOBAL APPEND PROPERTY GESTUREGRU_EXECUTABLES bench)
# A sanitizer build leaves out the bench (a timing tool, the largest one to compile) and its test:
# tools/test.sh runs that test in the Release stage; the library paths it times are sanitized by
# the predictor and trainer tests.
if(GESTUREGRU_SANITIZE)
  set_target_properties(bench PROPERTIES EXCLUDE_FROM_ALL ON)
endif()

# tools/fuzz/fuzz_<name>.cpp -> fuzz/fuzz-<name> (libFuzzer); tools/fuzz/make_fuzz_seeds.cpp writes
# the seed corpora. Run them with tools/fuzz.sh.
if(GESTUREGRU_FUZZ)
  file(GLOB fuzz_mains CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tools/fuzz/*.cpp)
  foreach(main ${fuzz_mains})
    get_filename_component(stem ${main} NAME_WE)
    string(REPLACE "_" "-" exe ${stem})
    add_executable(${exe} ${main})
    target_link_libraries(${exe} PRIVATE gesturegru)
    if(stem MATCHES "^fuzz_")
      target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
    endif()
    target_compile_definitions(${exe} PRIVATE GESTUREGRU_FUZZ_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    set_target_properties(${exe} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  endforeach()
endif()

if(GESTUREGRU_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # One test executable per folder of tests/ (tests/nn -> test-nn), so a module's tests build alone.
  # Each links only the module it tests (with that module's own dependencies): tests/<m> links
  # gesturegru_<m>, except the folders below. The workflow folders (curves, mpi, reliability) run
  # the built executables (tests/common/process.h) and link only what their own code reads.
  set(test_links_c3d gesturegru_motion)  # the C3D reader and writer of motion/
  set(test_links_render gesturegru_render gesturegru_corpus)  # synthetic takes as drawing input
  set(test_links_bench gesturegru_util)
  set(test_links_curves gesturegru_audio)
  set(test_links_reliability gesturegru_model)
  set(test_links_mpi gesturegru_model gesturegru_parallel)
  # A tiny trained model as the fixture (tests/common/tiny_model.h runs the trainer).
  set(test_links_predict gesturegru_predict gesturegru_train)
  set(test_links_evaluate gesturegru_evaluate gesturegru_train)
  set(test_links_onnx gesturegru_onnx gesturegru_train)
  set(tests_running_executables bench corpus curves evaluate mpi onnx predict reliability render train)
  get_property(all_executables GLOBAL PROPERTY GESTUREGRU_EXECUTABLES)
  if(GESTUREGRU_SANITIZE)
    list(REMOVE_ITEM all_executables bench)
  endif()
  file(GLOB test_dirs LIST_DIRECTORIES true ${PROJECT_SOURCE_DIR}/tests/*)
  foreach(dir ${test_dirs})
    get_filename_component(mod ${dir} NAME)
    if(NOT IS_DIRECTORY ${dir} OR mod STREQUAL "common" OR mod STREQUAL "golden" OR mod STREQUAL "fixtures")
      continue()
    endif()
    if(GESTUREGRU_SANITIZE AND mod STREQUAL "bench")
      continue()  # no bench in a sanitizer build (above)
    endif()
    file(GLOB_RECURSE test_sources CONFIGURE_DEPENDS ${dir}/*.cpp)
    if(NOT test_sources)
      continue()
    endif()
    add_executable(test-${mod} ${test_sources})
    target_include_directories(test-${mod} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
    if(DEFINED test_links_${mod})
      set(links ${test_links_${mod}})
    elseif(TARGET gesturegru_${mod})
      set(links gesturegru_${mod})
    else()
      message(FATAL_ERROR "tests/${mod}: no module gesturegru_${mod}; name what it links in CMakeLists.txt")
    endif()
    target_link_libraries(test-${mod} PRIVATE ${links} GTest::gtest GTest::gtest_main)
    if(mod IN_LIST tests_running_executables)
      add_dependencies(test-${mod} ${all_executables})
    endif()
    target_compile_definitions(test-${mod} PRIVATE
      GESTUREGRU_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      GESTUREGRU_BINARY_DIR="${PROJECT_BINARY_DIR}"
      GESTUREGRU_REALDATA_DEFAULT="${GESTUREGRU_REALDATA_DIR}")
    gtest_discover_tests(test-${mod} DISCOVERY_TIMEOUT 60
      PROPERTIES LABELS ${mod} ENVIRONMENT "GESTUREGRU_BIN_DIR=${PROJECT_BINARY_DIR}/bin")
  endforeach()
  # The module table's direction, checked on the sources (cmake/check_includes.cmake).
  set(include_rules)
  foreach(module ${GESTUREGRU_MODULES})
    gesturegru_allowed_modules(${module} allowed)
    string(REPLACE ";" "," allowed "${allowed}")
    list(APPEND include_rules "${module}=${allowed}")
  endforeach()
  add_test(NAME Architecture.IncludesPointDown
           COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} "-DRULES=${include_rules}"
                   -P ${PROJECT_SOURCE_DIR}/cmake/check_includes.cmake)
  set_tests_properties(Architecture.IncludesPointDown PROPERTIES LABELS architecture)
endif()

# The Python module and its pytest suite (tests/python, run by ctest): python/CMakeLists.txt.
if(GESTUREGRU_WITH_PYTHON)
  add_subdirectory(python)
endif()
