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

# ---- the library ----
file(GLOB CTRLAVATAR_HOST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/host/*.cpp)
file(GLOB CTRLAVATAR_NN_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/nn/*.cpp)
file(GLOB CTRLAVATAR_GEOMETRY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/geometry/*.cpp)
file(GLOB CTRLAVATAR_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/render/*.cpp)

add_library(ctrlavatar_lib STATIC
  ${CTRLAVATAR_HOST_SOURCES}
  ${CTRLAVATAR_NN_SOURCES}
  ${CTRLAVATAR_GEOMETRY_SOURCES}
  ${CTRLAVATAR_RENDER_SOURCES}
  ${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_kernels.cpp)
# The library is called ctrlavatar (libctrlavatar.a); the target name differs from the CLI's.
set_target_properties(ctrlavatar_lib PROPERTIES OUTPUT_NAME ctrlavatar POSITION_INDEPENDENT_CODE ON)
add_library(ctrlavatar::ctrlavatar ALIAS ctrlavatar_lib)
target_include_directories(ctrlavatar_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(ctrlavatar_lib PUBLIC CL_TARGET_OPENCL_VERSION=120)
target_link_libraries(ctrlavatar_lib
  PUBLIC OpenCL::OpenCL Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE ctrlavatar_warnings OpenSSL::Crypto clblast OpenImageIO::OpenImageIO
          TinyGLTF::TinyGLTF tinyobjloader::tinyobjloader PkgConfig::LIBZIP Threads::Threads)

# ---- the command-line tool ----
file(GLOB CTRLAVATAR_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/host/cli/*.cpp)
add_executable(ctrlavatar ${CTRLAVATAR_CLI_SOURCES})
target_link_libraries(ctrlavatar PRIVATE ctrlavatar_lib ctrlavatar_warnings CLI11::CLI11)

if(CTRLAVATAR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CTRLAVATAR_BUILD_BENCH)
  add_subdirectory(bench)
endif()
