cmake_minimum_required(VERSION 3.16)
project(agg_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

include(cmake/agg_fix_wheel_python_includes.cmake)
agg_fix_wheel_python_includes()

file(GLOB _msg_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS msg/*.msg)
file(GLOB _srv_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" CONFIGURE_DEPENDS srv/*.srv)
list(SORT _msg_files)
list(SORT _srv_files)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_msg_files}
  ${_srv_files}
  DEPENDENCIES std_msgs sensor_msgs geometry_msgs
)

# Interface packages generated at run time (types known only from a bag's schemas) reuse
# the same include fix.
install(FILES cmake/agg_fix_wheel_python_includes.cmake DESTINATION share/${PROJECT_NAME}/cmake)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
