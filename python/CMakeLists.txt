# The `sinew` Python module (pybind11), built when the top-level CMakeLists.txt found Debian's
# pybind11-dev and a Python 3 with its development files (Debian's /usr/bin/python3, which has
# numpy, preferred over whatever python3 comes first on PATH).
if(Python3_FOUND)
  # The tests (tests/CMakeLists.txt) run this interpreter, with or without the module.
  set(SINEW_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} PARENT_SCOPE)
endif()
if(NOT SINEW_PYTHON OR NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(STATUS "sinew: pybind11 or Python 3 development files not found; the Python module is not built")
  set(SINEW_PYTHON_MODULE OFF PARENT_SCOPE)
  return()
endif()
message(STATUS "sinew: Python module for ${Python3_EXECUTABLE} (pybind11 ${pybind11_VERSION})")
set(SINEW_PYTHON_MODULE ON PARENT_SCOPE)

pybind11_add_module(sinew_python MODULE sinew_module.cc)
set_target_properties(sinew_python PROPERTIES OUTPUT_NAME sinew
                                              LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(sinew_python PRIVATE sinew_export)
# The type stub next to the module, in the build tree and where it is installed.
add_custom_command(TARGET sinew_python POST_BUILD
                   COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/sinew.pyi
                           ${CMAKE_CURRENT_BINARY_DIR}/sinew.pyi)

# cmake --install: into the interpreter's site directory below the prefix
# (/usr/local/lib/python3.11/dist-packages on Debian), which Debian's python3 searches.
set(SINEW_PYTHON_INSTALL_DIR
    "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages"
    CACHE STRING "where cmake --install puts the sinew module, relative to the prefix")
install(TARGETS sinew_python LIBRARY DESTINATION ${SINEW_PYTHON_INSTALL_DIR})
install(FILES sinew.pyi DESTINATION ${SINEW_PYTHON_INSTALL_DIR})
