# ctrlavatar_embed_kernels(OUTPUT file.cpp KERNEL_DIR dir SOURCES a.cl b.cl ...)
# Builds the host tool host/embed/embed_kernels.cpp and runs it whenever a .cl file changes.
function(ctrlavatar_embed_kernels)
  cmake_parse_arguments(ARG "" "OUTPUT;KERNEL_DIR" "SOURCES" ${ARGN})
  if(NOT TARGET ctrlavatar_embed_kernels_tool)
    add_executable(ctrlavatar_embed_kernels_tool ${PROJECT_SOURCE_DIR}/host/embed/embed_kernels.cpp)
    target_link_libraries(ctrlavatar_embed_kernels_tool PRIVATE ctrlavatar_warnings)
  endif()
  add_custom_command(
    OUTPUT ${ARG_OUTPUT}
    COMMAND ctrlavatar_embed_kernels_tool ${ARG_OUTPUT} ${ARG_KERNEL_DIR} ${ARG_SOURCES}
    DEPENDS ctrlavatar_embed_kernels_tool ${ARG_SOURCES}
    COMMENT "Embedding OpenCL kernels"
    VERBATIM)
endfunction()
