# Finds every dependency; a missing one stops configuration with the Debian package to install.
# `bash tools/install-deps.sh` installs all of them.

macro(ctrlavatar_require found what package)
  if(NOT ${found})
    message(FATAL_ERROR
      "ctrlavatar: ${what} not found. On Debian 12 install it with:  apt-get install ${package}\n"
      "(or run `bash tools/install-deps.sh`, which installs everything the build needs)")
  endif()
endmacro()

find_package(Threads REQUIRED)

find_package(OpenCL QUIET)
ctrlavatar_require(OpenCL_FOUND "OpenCL (ICD loader and headers)" "ocl-icd-opencl-dev opencl-headers pocl-opencl-icd")

find_package(CLBlast QUIET CONFIG)
ctrlavatar_require(CLBlast_FOUND "CLBlast" "libclblast-dev")

find_package(Eigen3 3.3 QUIET CONFIG)
ctrlavatar_require(Eigen3_FOUND "Eigen3" "libeigen3-dev")


find_package(nlohmann_json 3 QUIET CONFIG)
ctrlavatar_require(nlohmann_json_FOUND "nlohmann JSON" "nlohmann-json3-dev")

find_package(CLI11 QUIET CONFIG)
ctrlavatar_require(CLI11_FOUND "CLI11" "libcli11-dev")

find_package(OpenSSL QUIET)
ctrlavatar_require(OPENSSL_FOUND "OpenSSL (SHA-256 for the program cache)" "libssl-dev")

# Debian builds tinygltf as a shared library (libtinygltf.so) with its own CMake package.
find_package(TinyGLTF QUIET CONFIG)
ctrlavatar_require(TinyGLTF_FOUND "tinygltf" "libtinygltf-dev")

# Debian builds tinyobjloader as a shared library with a CMake package.
find_package(tinyobjloader QUIET CONFIG)
ctrlavatar_require(tinyobjloader_FOUND "tinyobjloader (OBJ scans)" "libtinyobjloader-dev")

find_package(PkgConfig QUIET)
ctrlavatar_require(PKG_CONFIG_FOUND "pkg-config" "pkg-config")
pkg_check_modules(LIBZIP QUIET IMPORTED_TARGET libzip)
ctrlavatar_require(LIBZIP_FOUND "libzip" "libzip-dev")

# OpenImageIO through pkg-config: Debian 12's CMake package for it names the command-line tools
# of openimageio-tools as imported targets and fails when that package is absent.
pkg_check_modules(OIIO QUIET IMPORTED_TARGET OpenImageIO)
ctrlavatar_require(OIIO_FOUND "OpenImageIO" "libopenimageio-dev")
add_library(OpenImageIO::OpenImageIO ALIAS PkgConfig::OIIO)

if(CTRLAVATAR_BUILD_TESTS)
  find_package(GTest QUIET CONFIG)
  ctrlavatar_require(GTest_FOUND "GoogleTest" "libgtest-dev")
endif()
