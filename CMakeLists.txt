cmake_minimum_required(VERSION 3.21)
project(fc_esc NONE)
add_subdirectory(msgs_schema)

# Ament index entries so that `ros2 run <pkg> <exe>` finds each node when the
# venv prefix is on AMENT_PREFIX_PATH: a package marker, package.xml, and an
# executable in lib/<pkg>/ that runs the node's main() with this interpreter.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
foreach(_pkg fc_sim_node planner_node esc_tuner_node fc_foxglove)
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/marker/${_pkg}" "")
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/marker/${_pkg}"
    DESTINATION share/ament_index/resource_index/packages)
  install(FILES "${CMAKE_CURRENT_SOURCE_DIR}/${_pkg}/package.xml" DESTINATION share/${_pkg})
  set(NODE_PACKAGE ${_pkg})
  configure_file("${CMAKE_CURRENT_SOURCE_DIR}/resource/node_launcher.in"
    "${CMAKE_CURRENT_BINARY_DIR}/launchers/${_pkg}" @ONLY)
  install(PROGRAMS "${CMAKE_CURRENT_BINARY_DIR}/launchers/${_pkg}" DESTINATION lib/${_pkg})
endforeach()
# The shipped maps, also where ROS tools look for a package's files
# (get_package_share_directory). The simulator reads its package-data copy.
install(DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/fc_sim_node/maps/" DESTINATION share/fc_sim_node/maps
  FILES_MATCHING PATTERN "*.yaml")
