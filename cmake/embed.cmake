# bpc_embed(<target> <source file> <symbol>)
# Makes a text file of the source tree (an HTML template) available to
# <target>'s sources as `#include "embed/<symbol>.hpp"`, which defines
#   inline constexpr unsigned char <symbol>[] = {...};  (no terminating NUL)
# regenerated at build time whenever the file changes.
function(bpc_embed target file symbol)
  set(in ${PROJECT_SOURCE_DIR}/${file})
  set(out ${PROJECT_BINARY_DIR}/generated/embed/${symbol}.hpp)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${in} -DOUT=${out} -DSYMBOL=${symbol} -P ${PROJECT_SOURCE_DIR}/cmake/embed-file.cmake
    DEPENDS ${in} ${PROJECT_SOURCE_DIR}/cmake/embed-file.cmake
    COMMENT "Embedding ${file}")
  target_sources(${target} PRIVATE ${out})
  target_include_directories(${target} PRIVATE ${PROJECT_BINARY_DIR}/generated)
endfunction()
