cmake_minimum_required(VERSION 3.21)
project(fc_esc NONE)
# The pip build (scikit-build-core, cmake.source-dir = "cmake"). It lives
# here, beside a COLCON_IGNORE, so that colcon finds the ROS packages in
# the tree instead of stopping at a CMake project at its root.
get_filename_component(REPO "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
add_subdirectory("${REPO}/msgs_schema" msgs_schema)

# Ament index entries so that `ros2 run <pkg> <exe>` finds each node when the
# venv prefix is on AMENT_PREFIX_PATH: a package marker, package.xml, and an
# executable in lib/<pkg>/ that runs the node's main() with this interpreter.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
foreach(_pkg fc_sim_node planner_node esc_tuner_node fc_foxglove)
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/marker/${_pkg}" "")
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/marker/${_pkg}"
    DESTINATION share/ament_index/resource_index/packages)
  install(FILES "${REPO}/ros/${_pkg}/package.xml" DESTINATION share/${_pkg})
  set(NODE_PACKAGE ${_pkg})
  configure_file("${REPO}/resource/node_launcher.in"
    "${CMAKE_CURRENT_BINARY_DIR}/launchers/${_pkg}" @ONLY)
  install(PROGRAMS "${CMAKE_CURRENT_BINARY_DIR}/launchers/${_pkg}" DESTINATION lib/${_pkg})
endforeach()
# The shipped maps, also where ROS tools look for a package's files
# (get_package_share_directory). The simulator reads its package-data copy.
install(DIRECTORY "${REPO}/fc_sim_node/maps/" DESTINATION share/fc_sim_node/maps
  FILES_MATCHING PATTERN "*.yaml")

# The hot cores compiled with mypyc, each extension module installed next to
# the .py it comes from; fc_native loads one or the other at import
# (docs/simulator.md "Speed"). FC_ESC_PURE (a CMake option, or the variable
# in the environment of the build) gives a pure-Python install. Either way
# fc_native/build.json records what the build was asked for.
option(FC_ESC_PURE "Install the cores as Python source only, nothing compiled" OFF)
if(DEFINED ENV{FC_ESC_PURE} AND NOT "$ENV{FC_ESC_PURE}" STREQUAL "" AND NOT "$ENV{FC_ESC_PURE}" STREQUAL "0")
  set(FC_ESC_PURE ON)
endif()
set(FC_NATIVE_MODULES
  fc_sim_node/digout.py fc_sim_node/events.py fc_sim_node/fleet.py fc_sim_node/floor.py
  fc_sim_node/kinematics.py fc_sim_node/lanes.py fc_sim_node/metrics.py fc_sim_node/request.py
  fc_sim_node/resource.py fc_sim_node/stations.py fc_sim_node/storage.py
  planner_node/block.py planner_node/search.py)
# The packages mypyc reads: the compiled modules' and those they import.
set(FC_NATIVE_PACKAGES fc_native fc_tunables fc_digout fc_sim_node planner_node)
if(FC_ESC_PURE)
  set(_compiled "[]")
else()
  set(_native "${CMAKE_CURRENT_BINARY_DIR}/native")
  set(_sources)
  set(_copy)
  foreach(_pkg ${FC_NATIVE_PACKAGES})
    file(GLOB _py "${REPO}/${_pkg}/*.py")
    list(APPEND _sources ${_py})
    list(APPEND _copy COMMAND "${CMAKE_COMMAND}" -E copy_directory "${REPO}/${_pkg}" "${_native}/src/${_pkg}")
  endforeach()
  # mypyc runs in a copy of the packages, so that the checkout gets no build files.
  add_custom_command(OUTPUT "${_native}/stamp"
    COMMAND "${CMAKE_COMMAND}" -E rm -rf "${_native}/src"
    COMMAND "${CMAKE_COMMAND}" -E make_directory "${_native}/src"
    ${_copy}
    COMMAND "${CMAKE_COMMAND}" -E chdir "${_native}/src"
      "${Python3_EXECUTABLE}" -m mypyc --ignore-missing-imports ${FC_NATIVE_MODULES}
    COMMAND "${CMAKE_COMMAND}" -E touch "${_native}/stamp"
    DEPENDS ${_sources}
    COMMENT "mypyc: compiling the simulator's and the planner's cores")
  add_custom_target(native ALL DEPENDS "${_native}/stamp")
  install(DIRECTORY "${_native}/src/" DESTINATION "${SKBUILD_PLATLIB_DIR}"
    FILES_MATCHING PATTERN "*.so" PATTERN "build" EXCLUDE PATTERN ".mypy_cache" EXCLUDE)
  string(REPLACE ";" "\", \"" _compiled "${FC_NATIVE_MODULES}")
  set(_compiled "[\"${_compiled}\"]")
endif()
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/build.json" "{\"compiled\": ${_compiled}}\n")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/build.json" DESTINATION "${SKBUILD_PLATLIB_DIR}/fc_native")
