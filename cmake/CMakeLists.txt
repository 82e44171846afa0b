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
