# cmake -DIN=<file> -DOUT=<header> -DSYMBOL=<name> -P embed-file.cmake
# Writes <header> with the bytes of <file> as a C++ array (see embed.cmake).
file(READ ${IN} hex HEX)
string(LENGTH "${hex}" n)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," body "${hex}")
string(REGEX REPLACE "((0x[0-9a-f][0-9a-f],){32})" "\\1\n" body "${body}")
math(EXPR bytes "${n} / 2")
file(WRITE ${OUT}.tmp "// Generated from ${IN} by cmake/embed-file.cmake; do not edit.\n#pragma once\n#include <cstddef>\n"
     "inline constexpr unsigned char ${SYMBOL}[] = {\n${body}\n};\n"
     "inline constexpr std::size_t ${SYMBOL}_size = ${bytes};\n")
file(RENAME ${OUT}.tmp ${OUT})
