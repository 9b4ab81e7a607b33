# The readers under libFuzzer with AddressSanitizer (leaks included) and UndefinedBehaviorSanitizer.
# A project of its own, built with clang: `bash tools/fuzz.sh SECONDS` configures, builds and runs
# it (SECONDS=0 replays the kept corpus only, as the test suite does).
cmake_minimum_required(VERSION 3.20)
project(ctrlavatar_fuzz CXX)
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzzers need clang: cmake -DCMAKE_CXX_COMPILER=clang++ (apt-get install clang libclang-rt-14-dev)")
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
get_filename_component(ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)

find_package(nlohmann_json 3 REQUIRED CONFIG)
find_package(tinyobjloader REQUIRED CONFIG)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)

# CTRLAVATAR_FUZZ_OPT: tools/fuzz.sh passes -O0 for the suite's replay (each input runs once:
# compiling is the cost) and -O1 for fuzzing (millions of runs).
if(NOT DEFINED CTRLAVATAR_FUZZ_OPT)
  set(CTRLAVATAR_FUZZ_OPT -O0)
endif()
set(SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g ${CTRLAVATAR_FUZZ_OPT})
# The readers' folders, whole: host code with no device work of its own. A static library, so a
# fuzzer links only the objects its reader reaches (the device-side files in geometry/mesh are
# compiled, never linked: no OpenCL runtime here).
set(READER_FOLDERS host/base geometry/mesh geometry/io geometry/body geometry/dataset geometry/synth)
set(READER_SOURCES)
foreach(folder ${READER_FOLDERS})
  file(GLOB found CONFIGURE_DEPENDS ${ROOT}/${folder}/*.cpp)
  list(APPEND READER_SOURCES ${found})
endforeach()
add_library(fuzzed_readers STATIC ${READER_SOURCES})
target_compile_definitions(fuzzed_readers PUBLIC CL_TARGET_OPENCL_VERSION=120)
target_include_directories(fuzzed_readers PUBLIC ${ROOT})
target_compile_options(fuzzed_readers PUBLIC ${SANITIZE} -fsanitize=fuzzer-no-link)
target_link_options(fuzzed_readers PUBLIC -fsanitize=address,undefined)
find_package(TinyGLTF REQUIRED CONFIG)
find_package(Eigen3 REQUIRED CONFIG)
target_link_libraries(fuzzed_readers PUBLIC nlohmann_json::nlohmann_json tinyobjloader::tinyobjloader PkgConfig::LIBZIP TinyGLTF::TinyGLTF Eigen3::Eigen)

foreach(target ply obj npy npz pose_json gltf_scan bvh garment_binding)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE fuzzed_readers)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
