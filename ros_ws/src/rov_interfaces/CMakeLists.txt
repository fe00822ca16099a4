cmake_minimum_required(VERSION 3.16)
project(rov_interfaces NONE)
# C and C++ for the generated type supports (enabled explicitly so that a missing compiler fails
# here with CMake's own message).
enable_language(C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

# The PyPI ROS 2 wheels were built on a machine whose Python lived elsewhere: the
# rosidl_generator_py targets of std_msgs and builtin_interfaces name that machine's Python (and
# numpy) include directories in INTERFACE_INCLUDE_DIRECTORIES, which CMake rejects as missing
# paths. Keep only the entries that exist here and add this machine's Python3 and numpy include
# directories instead.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
foreach(_target
    std_msgs::std_msgs__rosidl_generator_py
    builtin_interfaces::builtin_interfaces__rosidl_generator_py)
  if(TARGET ${_target})
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    set(_kept "")
    foreach(_dir IN LISTS _dirs)
      if(EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      endif()
    endforeach()
    list(APPEND _kept ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    list(REMOVE_DUPLICATES _kept)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()

# Installed libraries find each other without LD_LIBRARY_PATH: lib/*.so next to each other, the
# Python extensions (lib/python3.X/site-packages/rov_interfaces/) three levels below lib/. The
# ROS wheels' own libraries come from the venv's LD_LIBRARY_PATH (ros_wheels_bootstrapper).
set(CMAKE_INSTALL_RPATH "$ORIGIN;$ORIGIN/../../..")

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/CbfState.msg"
  "msg/Clearance.msg"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
