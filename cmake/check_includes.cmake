# The dependency direction of CMakeLists.txt's module table, checked on the sources: every
# `#include "gesturegru/<x>/..."` in src/<m>/ and include/gesturegru/<m>/ must name a module <m>
# may depend on. Run by ctest (Architecture.IncludesPointDown) as
#   cmake -DSOURCE_DIR=<root> "-DRULES=util=util;nn=nn,util;..." -P cmake/check_includes.cmake
# RULES: one <module>=<allowed,...> per module (from gesturegru_allowed_modules). Fails listing
# every upward include with its file.
cmake_minimum_required(VERSION 3.20)
set(failures 0)
foreach(rule ${RULES})
  string(REPLACE "=" ";" parts "${rule}")
  list(GET parts 0 module)
  list(GET parts 1 allowed)
  string(REPLACE "," ";" allowed "${allowed}")
  file(GLOB_RECURSE files ${SOURCE_DIR}/src/${module}/* ${SOURCE_DIR}/include/gesturegru/${module}/*)
  foreach(file ${files})
    file(STRINGS ${file} lines REGEX "^[ \t]*#[ \t]*include[ \t]*\"gesturegru/")
    foreach(line ${lines})
      string(REGEX REPLACE "^[ \t]*#[ \t]*include[ \t]*\"gesturegru/([^/\"]+)/.*$" "\\1" included "${line}")
      if(NOT included IN_LIST allowed)
        file(RELATIVE_PATH shown ${SOURCE_DIR} ${file})
        message(SEVERE_WARNING "${shown}: ${line}: module '${module}' may include only ${allowed}")
        math(EXPR failures "${failures} + 1")
      endif()
    endforeach()
  endforeach()
endforeach()
if(failures GREATER 0)
  message(FATAL_ERROR "${failures} include(s) against the dependency direction (CMakeLists.txt, module table)")
endif()
message(STATUS "every include of src/ and include/gesturegru/ points down the module table")
