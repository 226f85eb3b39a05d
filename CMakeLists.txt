cmake_minimum_required(VERSION 3.16)
project(buildmpc_ros NONE)
enable_language(C CXX)

# Builds the package's ROS 2 interfaces (msg/) with rosidl and installs the ROS side of the
# package: ament index marker, package.xml, message definitions, configuration files and one
# executable per node under lib/buildmpc_ros (where `ros2 run` looks).
#
# Two ways in:
# - `make setup` configures this against the ROS 2 wheels in the project's venv and installs
#   into the venv (the Python sources are installed editable by pip; the generated message
#   modules are copied next to them, see the Makefile);
# - colcon in a ROS 2 workspace (`colcon build --packages-select buildmpc_ros`), which installs
#   the Python package too (BUILDMPC_INSTALL_PYTHON=ON, the default).

option(BUILDMPC_INSTALL_PYTHON "Install the buildmpc_ros Python sources with ament" ON)

find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

file(GLOB _msg_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/msg/*.msg")
list(SORT _msg_files)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_msg_files}
  DEPENDENCIES std_msgs builtin_interfaces
)

# The ROS 2 wheels were built in a manylinux container and export include directories of that
# container's Python (/opt/python/...), which CMake rejects at generate time. Point the imported
# targets at this machine's Python and NumPy headers instead.
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_includes ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_includes)
    list(FILTER _includes EXCLUDE REGEX "^/opt/python/")
    list(APPEND _includes ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    list(REMOVE_DUPLICATES _includes)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_includes}")
  endif()
endforeach()

if(BUILDMPC_INSTALL_PYTHON)
  install(DIRECTORY buildmpc_ros DESTINATION "${PYTHON_INSTALL_DIR}"
    PATTERN "__pycache__" EXCLUDE
    PATTERN "msg" EXCLUDE
    PATTERN "*.so" EXCLUDE)
endif()

# One small Python launcher per executable, found by `ros2 run buildmpc_ros <exe>`.
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/buildmpc_ros/nodes/executables.txt" _executables
  REGEX "^[a-z_]+$")
foreach(_exe IN LISTS _executables)
  set(_launcher "${CMAKE_CURRENT_BINARY_DIR}/launchers/${_exe}")
  file(WRITE "${_launcher}"
    "#!${Python3_EXECUTABLE}\n"
    "import sys\n\n"
    "from buildmpc_ros.nodes.${_exe} import main\n\n"
    "sys.exit(main())\n")
  install(PROGRAMS "${_launcher}" DESTINATION lib/${PROJECT_NAME})
endforeach()

install(DIRECTORY config DESTINATION share/${PROJECT_NAME})

ament_package()
