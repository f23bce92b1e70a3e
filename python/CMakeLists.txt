# The Python module gesturegru: python/gesturegru/ (the package's Python files) and the extension
# gesturegru._core (python/src/*.cpp over the same static libraries as the executables). The
# package is assembled in <build>/python/gesturegru, so PYTHONPATH=<build>/python imports it
# from the build tree; python/setup.py installs it with pip (docs/python.md).
file(GLOB module_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# NO_EXTRAS: no link-time optimisation (the libraries' objects are those of the executables
# either way) and no stripping; a shorter link.
pybind11_add_module(gesturegru_python MODULE NO_EXTRAS ${module_sources})
target_link_libraries(gesturegru_python PRIVATE gesturegru_train gesturegru_evaluate)
target_include_directories(gesturegru_python PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
set(package_dir ${PROJECT_BINARY_DIR}/python/gesturegru)
set_target_properties(gesturegru_python PROPERTIES OUTPUT_NAME _core LIBRARY_OUTPUT_DIRECTORY ${package_dir}
                                                   UNITY_BUILD OFF)
file(GLOB package_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gesturegru/*.py
     ${CMAKE_CURRENT_SOURCE_DIR}/gesturegru/*.pyi ${CMAKE_CURRENT_SOURCE_DIR}/gesturegru/py.typed)
set(package_copies)
foreach(file ${package_files})
  get_filename_component(name ${file} NAME)
  add_custom_command(OUTPUT ${package_dir}/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${file} ${package_dir}/${name}
                     DEPENDS ${file} VERBATIM)
  list(APPEND package_copies ${package_dir}/${name})
endforeach()
add_custom_target(gesturegru_python_package DEPENDS ${package_copies})
add_dependencies(gesturegru_python gesturegru_python_package)

if(GESTUREGRU_TESTS)
  # One ctest entry per test file of tests/python (so that ctest -j runs them side by side), each
  # `python3 -m pytest <file>` with the build tree's package and executables (make-synthetic-corpus,
  # train-speech2motion, predict, evaluate: every executable is part of the default build).
  file(MAKE_DIRECTORY ${PROJECT_BINARY_DIR}/python-tests)  # each file's --basetemp (emptied by pytest)
  file(GLOB python_tests CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/python/test_*.py)
  foreach(test_file ${python_tests})
    get_filename_component(stem ${test_file} NAME_WE)
    add_test(NAME PythonTest.${stem}
             COMMAND ${Python_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider
                     --basetemp=${PROJECT_BINARY_DIR}/python-tests/${stem} ${test_file}
             WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/tests/python)
    set_tests_properties(PythonTest.${stem} PROPERTIES LABELS python ENVIRONMENT
      "PYTHONPATH=${PROJECT_BINARY_DIR}/python;GESTUREGRU_BIN_DIR=${PROJECT_BINARY_DIR}/bin;GESTUREGRU_SOURCE_DIR=${PROJECT_SOURCE_DIR};GESTUREGRU_REALDATA_DEFAULT=${GESTUREGRU_REALDATA_DIR};PYTHONDONTWRITEBYTECODE=1")
  endforeach()
endif()
