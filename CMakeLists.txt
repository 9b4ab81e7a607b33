cmake_minimum_required(VERSION 3.20)
project(ctrlavatar VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(CTRLAVATAR_BUILD_TESTS "Build the GoogleTest suites" ON)
option(CTRLAVATAR_BUILD_BENCH "Build the benchmarks under bench/" ON)
option(CTRLAVATAR_WERROR "Treat compiler warnings as errors" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(Dependencies)
include(EmbedKernels)

# Warnings on for everything we compile ourselves.
add_library(ctrlavatar_warnings INTERFACE)
target_compile_options(ctrlavatar_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter)
if(CTRLAVATAR_WERROR)
  target_compile_options(ctrlavatar_warnings INTERFACE -Werror)
endif()

# ---- kernels/: every .cl file, #includes expanded, embedded in the library ----
file(GLOB CTRLAVATAR_KERNEL_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/kernels/*.cl)
ctrlavatar_embed_kernels(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_kernels.cpp
  KERNEL_DIR ${CMAKE_CURRENT_SOURCE_DIR}/kernels
  SOURCES ${CTRLAVATAR_KERNEL_FILES})

# ---- the libraries: one per layer, each linking only the layers before it ----
# host/base → host/ocl → nn → geometry → render → host/stages → host/cli. A layer that reaches
# up fails to link (its tests link only their own layer), and tools/check_layering.py, run by
# CTest, fails on an include that points up.
function(ctrlavatar_layer name)
  cmake_parse_arguments(L "" "" "FOLDERS;EXTRA" ${ARGN})
  set(sources)
  foreach(folder ${L_FOLDERS})
    file(GLOB found CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp)
    list(APPEND sources ${found})
  endforeach()
  add_library(${name} STATIC ${sources} ${L_EXTRA})
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ctrlavatar_warnings)
endfunction()

ctrlavatar_layer(ctrlavatar_base FOLDERS host/base)
target_link_libraries(ctrlavatar_base PRIVATE OpenSSL::Crypto)

ctrlavatar_layer(ctrlavatar_ocl FOLDERS host/ocl EXTRA ${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_kernels.cpp)
target_compile_definitions(ctrlavatar_ocl PUBLIC CL_TARGET_OPENCL_VERSION=120)
target_link_libraries(ctrlavatar_ocl PUBLIC ctrlavatar_base OpenCL::OpenCL)

ctrlavatar_layer(ctrlavatar_nn FOLDERS nn)
target_link_libraries(ctrlavatar_nn PUBLIC ctrlavatar_ocl Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE clblast)

ctrlavatar_layer(ctrlavatar_geometry FOLDERS geometry/mesh geometry/io geometry/body geometry/fields geometry/deform
                                             geometry/dataset geometry/avatar geometry/synth)
target_link_libraries(ctrlavatar_geometry PUBLIC ctrlavatar_nn
  PRIVATE OpenImageIO::OpenImageIO TinyGLTF::TinyGLTF tinyobjloader::tinyobjloader PkgConfig::LIBZIP Threads::Threads)

ctrlavatar_layer(ctrlavatar_render FOLDERS render)
target_link_libraries(ctrlavatar_render PUBLIC ctrlavatar_geometry PRIVATE OpenImageIO::OpenImageIO)
# The host rasterizer repeats the kernels' float arithmetic bit for bit (kernels/render_raster.cl
# turns contraction off too): no fused multiply-adds even where the flags allow them.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/render/rasterizer.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

ctrlavatar_layer(ctrlavatar_stages FOLDERS host/stages)
target_link_libraries(ctrlavatar_stages PUBLIC ctrlavatar_render)

# Everything (the CLI, the benches): the top layer, which brings the rest.
add_library(ctrlavatar_lib INTERFACE)
target_link_libraries(ctrlavatar_lib INTERFACE ctrlavatar_stages)
add_library(ctrlavatar::ctrlavatar ALIAS ctrlavatar_lib)

# ---- the command-line tool: the commands as a library (tests run them in-process), main() apart ----
ctrlavatar_layer(ctrlavatar_cli FOLDERS host/cli)
get_target_property(cli_sources ctrlavatar_cli SOURCES)
list(FILTER cli_sources EXCLUDE REGEX "/host/cli/main\\.cpp$")
set_property(TARGET ctrlavatar_cli PROPERTY SOURCES ${cli_sources})
target_link_libraries(ctrlavatar_cli PUBLIC ctrlavatar_stages CLI11::CLI11)
add_executable(ctrlavatar ${CMAKE_CURRENT_SOURCE_DIR}/host/cli/main.cpp)
target_link_libraries(ctrlavatar PRIVATE ctrlavatar_cli ctrlavatar_warnings)

if(CTRLAVATAR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CTRLAVATAR_BUILD_BENCH)
  add_subdirectory(bench)
endif()
