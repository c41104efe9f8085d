# The ROS 2 Jazzy wheels from PyPI export *__rosidl_generator_py targets whose
# INTERFACE_INCLUDE_DIRECTORIES point at the interpreter of the machine that built the
# wheels (/opt/python/cp311-cp311/...). Rewrite them to this interpreter's Python and
# NumPy include directories. On a normal ROS 2 install from apt the directories exist and
# nothing is changed. Call after every find_package() of an interface package.
function(agg_fix_wheel_python_includes)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
  get_property(_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    if(NOT _target MATCHES "__rosidl_generator_py$")
      continue()
    endif()
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_missing FALSE)
    foreach(_dir IN LISTS _dirs)
      if(NOT EXISTS "${_dir}")
        set(_missing TRUE)
      endif()
    endforeach()
    if(_missing)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES
        "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
    endif()
  endforeach()
endfunction()
