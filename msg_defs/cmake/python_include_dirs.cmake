# Included by the interface packages of msg_defs/ (uvg_ros_msgs, tf2_msgs).
#
# The PyPI ROS 2 wheels were built on a manylinux host, and the imported targets
# <pkg>::<pkg>__rosidl_generator_py they export still name that host's Python and NumPy
# include dirs (/opt/python/cp311-cp311/include/python3.11 and
# .../site-packages/numpy/_core/include). Our Python extension links those targets, and
# CMake refuses to generate when an imported target names an include dir that does not
# exist. So, in this build only, every such missing dir is replaced by the ones of the
# Python that builds us (the same find_package(Python3) call as rosidl_generator_py's);
# the wheels' files stay exactly as pip installed them. On a full ROS 2 install all
# those dirs exist and nothing changes. Any other missing dir is left alone, so CMake
# still reports it by name.
set(Python3_FIND_UNVERSIONED_NAMES FIRST)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)

function(uvg_replace_missing_python_include_dirs)
  get_property(imported DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(target IN LISTS imported)
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT dirs)
      continue()
    endif()
    set(fixed "")
    set(changed FALSE)
    foreach(dir IN LISTS dirs)
      if(dir MATCHES "^\\$<" OR EXISTS "${dir}")
        list(APPEND fixed "${dir}")                        # generator expression, or fine
      elseif(dir MATCHES "/numpy/_?core/include/?$")
        list(APPEND fixed ${Python3_NumPy_INCLUDE_DIRS})
        set(changed TRUE)
      elseif(dir MATCHES "/include/python3\\.[0-9]+t?/?$")
        list(APPEND fixed ${Python3_INCLUDE_DIRS})
        set(changed TRUE)
      else()
        list(APPEND fixed "${dir}")
      endif()
    endforeach()
    if(changed)
      list(REMOVE_DUPLICATES fixed)
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${fixed}")
      message(STATUS "${target}: missing Python/NumPy include dirs replaced by this build's")
    endif()
  endforeach()
endfunction()
