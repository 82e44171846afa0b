cmake_minimum_required(VERSION 3.21)
project(msgs_schema)

# Locate the ament prefix(es) installed by the ros-jazzy wheels: the venv, or
# pip's isolated build environment.
if(NOT Python3_EXECUTABLE)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
endif()
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c
    "import sys, pathlib; print(';'.join(dict.fromkeys(str(pathlib.Path(p).resolve().parents[2]) for p in sys.path if p.endswith('site-packages') and (pathlib.Path(p).resolve().parents[2] / 'share' / 'ament_cmake_core').is_dir())))"
  OUTPUT_VARIABLE ROS_PREFIXES OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
message(STATUS "ROS prefixes from wheels: ${ROS_PREFIXES}")
list(PREPEND CMAKE_PREFIX_PATH ${ROS_PREFIXES})
string(REPLACE ";" ":" _ament_prefix "${ROS_PREFIXES}")
set(ENV{AMENT_PREFIX_PATH} "${_ament_prefix}")

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Throughput.msg"
  "msg/StationState.msg"
  "msg/StationStatus.msg"
  "msg/DigoutAction.msg"
  "msg/EscParameter.msg"
  "msg/EscState.msg"
  "srv/PlanDigout.srv"
  DEPENDENCIES std_msgs builtin_interfaces)

# The ros-* wheels export <pkg>__rosidl_generator_py targets whose include
# directories point into their build container; use this interpreter's.
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_t IN LISTS _imported)
  if(_t MATCHES "__rosidl_generator_py$")
    set_property(TARGET ${_t} PROPERTY INTERFACE_INCLUDE_DIRECTORIES
      "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

# rosidl_generator_py exports the library with this interpreter's include
# directories, and CMake refuses to export a path inside the source tree, which
# NumPy's headers are when the venv is the checkout's .venv (make installs
# without build isolation). They are needed to build the library, not to use it.
set(_py_includes ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
list(TRANSFORM _py_includes REPLACE "(.+)" "$<BUILD_INTERFACE:\\1>")
set_property(TARGET ${PROJECT_NAME}__rosidl_generator_py PROPERTY INTERFACE_INCLUDE_DIRECTORIES "${_py_includes}")

ament_package()
