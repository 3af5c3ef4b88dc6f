cmake_minimum_required(VERSION 3.16)
project(granular_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)

# Every msg/*.msg and srv/*.srv file is an interface. The Rust crate
# nodes/granular_msgs reads the same directories, so adding a file here adds
# it on both sides.
file(GLOB _msg_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS "msg/*.msg")
file(GLOB _srv_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS "srv/*.srv")
list(SORT _msg_files)
list(SORT _srv_files)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_msg_files}
  ${_srv_files}
  DEPENDENCIES builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
