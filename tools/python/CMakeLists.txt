# The Python module crowdgail (docs/python.md): the C++ core crowdgail._core (pybind11) and the
# pure-Python package around it, assembled in build/python/crowdgail/ so that
# `PYTHONPATH=build/python python3 -c "import crowdgail"` works from the build tree.
# The engine's static libraries go into a shared object, so they are compiled position-independent
# (-fPIC changes addressing only, not arithmetic: outputs stay byte-identical).
set_target_properties(crowdgail_sim crowdgail_learning PROPERTIES POSITION_INDEPENDENT_CODE ON)

pybind11_add_module(crowdgail_python MODULE NO_EXTRAS module.cpp step_env.cpp vec_env.cpp arrays.cpp)
target_include_directories(crowdgail_python PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(crowdgail_python PRIVATE crowdgail_learning crowdgail_sim)
set_target_properties(crowdgail_python PROPERTIES
  OUTPUT_NAME _core
  CXX_VISIBILITY_PRESET hidden
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/crowdgail)

file(GLOB CROWDGAIL_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/crowdgail/*.py)
# The package's .py files, copied on every build (copy_if_different: cheap).
add_custom_target(crowdgail_python_package ALL
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/python/crowdgail
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CROWDGAIL_PY_SOURCES} ${CMAKE_BINARY_DIR}/python/crowdgail/
  COMMENT "crowdgail Python package -> build/python/crowdgail")
add_dependencies(crowdgail_python crowdgail_python_package)
