cmake_minimum_required(VERSION 3.16)
project(eyerobot_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PathSample.msg"
  "msg/SampleRequest.msg"
  "msg/TaskDelta.msg"
  "msg/ControllerStatus.msg"
  "srv/StartPath.srv"
  "srv/EnterEye.srv"
  DEPENDENCIES std_msgs geometry_msgs
)

# The ROS 2 wheels from PyPI were built in a manylinux image: the Python
# generator targets they export name that image's Python and numpy include
# directories (/opt/python/...), which do not exist here. Point every imported
# target that names them at the Python that configures this build.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs AND "${_dirs}" MATCHES "/opt/python/")
    list(FILTER _dirs EXCLUDE REGEX "^/opt/python/")
    list(APPEND _dirs ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    list(REMOVE_DUPLICATES _dirs)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_dirs}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
