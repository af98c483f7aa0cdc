cmake_minimum_required(VERSION 3.16)
# Messages only. rosidl generates C, C++ and Python code and type-support
# libraries, so a C and a C++ compiler are needed.
project(ephem_interfaces C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

set(msg_files
  "msg/KnowledgeQuery.msg"
  "msg/KnowledgeResponse.msg"
  "msg/Observation.msg"
  "msg/Command.msg"
  "msg/ObservationBatch.msg"
  "msg/CommandBatch.msg"
  "msg/KnowledgeState.msg"
  "msg/WorldEvent.msg"
  "msg/WorldState.msg"
  "msg/TrialStatus.msg"
  "msg/TrialConfig.msg"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

# The ROS 2 wheels from PyPI are built in a manylinux image whose Python lives
# in /opt/python/cp3XX-cp3XX; their exported CMake targets still name that
# Python's include folder and its numpy include folder, which do not exist
# here ("Imported target ... includes non-existent path"). Point such paths
# at the Python this build uses. A stock /opt/ros install has no such paths,
# so this loop changes nothing there.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
if(CMAKE_VERSION VERSION_GREATER_EQUAL 3.21)
  get_directory_property(_ephem_imported IMPORTED_TARGETS)
  foreach(_target IN LISTS _ephem_imported)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_fixed "")
    set(_changed FALSE)
    foreach(_dir IN LISTS _dirs)
      if(NOT _dir MATCHES "^\\$<" AND NOT EXISTS "${_dir}")
        if(_dir MATCHES "numpy/(_core/|core/)?include$")
          set(_dir ${Python3_NumPy_INCLUDE_DIRS})
          set(_changed TRUE)
        elseif(_dir MATCHES "/include/python3\\.[0-9]+$")
          set(_dir ${Python3_INCLUDE_DIRS})
          set(_changed TRUE)
        endif()
      endif()
      list(APPEND _fixed ${_dir})
    endforeach()
    if(_changed)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
    endif()
  endforeach()
endif()
