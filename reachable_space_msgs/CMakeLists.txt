cmake_minimum_required(VERSION 3.16)
project(reachable_space_msgs C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(shape_msgs REQUIRED)

# The PyPI ROS wheels export *__rosidl_generator_py targets whose include
# directories point at the build host (/opt/python/...). CMake refuses to
# generate with non-existent include paths, so keep only the ones that exist.
# On a regular ROS install every entry exists and this is a no-op.
foreach(_pkg std_msgs geometry_msgs shape_msgs builtin_interfaces)
  set(_tgt "${_pkg}::${_pkg}__rosidl_generator_py")
  if(TARGET ${_tgt})
    get_target_property(_dirs ${_tgt} INTERFACE_INCLUDE_DIRECTORIES)
    if(_dirs)
      set(_kept "")
      foreach(_d IN LISTS _dirs)
        if(EXISTS "${_d}" OR _d MATCHES "^\\$<")
          list(APPEND _kept "${_d}")
        endif()
      endforeach()
      set_target_properties(${_tgt} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ReachablePolytope.msg"
  "msg/ReachablePolytopeArray.msg"
  "msg/EnvironmentPlanes.msg"
  DEPENDENCIES std_msgs geometry_msgs shape_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
