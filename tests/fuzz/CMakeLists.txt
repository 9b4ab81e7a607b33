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

set(SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1)
# Only the readers (no OpenCL): what a user's file reaches.
add_library(fuzzed_readers STATIC
  ${ROOT}/geometry/ply_io.cpp ${ROOT}/geometry/obj_io.cpp ${ROOT}/geometry/triangle_mesh.cpp
  ${ROOT}/geometry/load_error.cpp ${ROOT}/geometry/npy.cpp ${ROOT}/geometry/npz.cpp
  ${ROOT}/geometry/gltf_model.cpp ${ROOT}/geometry/gltf_scan_io.cpp ${ROOT}/geometry/body_model.cpp
  ${ROOT}/geometry/pose_io.cpp ${ROOT}/geometry/smplx_pose.cpp ${ROOT}/geometry/rotation.cpp ${ROOT}/geometry/kinematics.cpp
  ${ROOT}/geometry/bvh.cpp ${ROOT}/geometry/smplx_model.cpp ${ROOT}/geometry/gltf_skin.cpp ${ROOT}/geometry/gltf_animation.cpp
  ${ROOT}/geometry/part_labels.cpp ${ROOT}/geometry/joint_map.cpp ${ROOT}/geometry/garment_binding_io.cpp
  ${ROOT}/host/atomic_file.cpp ${ROOT}/host/subject.cpp)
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
