# The native nodes, built on the rcl that the ROS wheels install into the Python
# environment (its prefix: include/<package>/, lib/, and the wheels' bundled libraries in
# site-packages/ros_*.libs).  There is no ament_cmake there, so the ament index entry
# that `ros2 run` and the launcher look up is installed by hand.
cmake_minimum_required(VERSION 3.16)
project(vdp_native C)

find_package(Python3 3.11 REQUIRED COMPONENTS Interpreter Development.Embed)
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c "import sys, sysconfig; print(sys.prefix, end=''); print(';' + sysconfig.get_path('purelib'), end='')"
  OUTPUT_VARIABLE PYTHON_PATHS COMMAND_ERROR_IS_FATAL ANY)
list(GET PYTHON_PATHS 0 ROS_PREFIX)
list(GET PYTHON_PATHS 1 SITE_PACKAGES)
if(NOT EXISTS "${ROS_PREFIX}/include/rcl/rcl/rcl.h")
  message(FATAL_ERROR "vdp_native: no rcl headers under ${ROS_PREFIX}/include: build from the "
                      "project's virtual environment (scripts/setup)")
endif()
file(GLOB ROS_INCLUDE_DIRS LIST_DIRECTORIES true "${ROS_PREFIX}/include/*")
file(GLOB WHEEL_LIBRARY_DIRS LIST_DIRECTORIES true "${SITE_PACKAGES}/ros_*.libs")

# The wheels' libraries find each other through the executable's RPATH (not RUNPATH,
# which would not reach their own dependencies); some of them need libpython.
set(CMAKE_SKIP_BUILD_RPATH FALSE)
set(CMAKE_BUILD_WITH_INSTALL_RPATH TRUE)
set(CMAKE_INSTALL_RPATH "${ROS_PREFIX}/lib;${WHEEL_LIBRARY_DIRS}")
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH TRUE)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

set(MESSAGE_LIBRARIES)
foreach(package geometry_msgs rosgraph_msgs sensor_msgs std_msgs trajectory_msgs)
  list(APPEND MESSAGE_LIBRARIES ${package}__rosidl_generator_c ${package}__rosidl_typesupport_c)
endforeach()

# The version the nodes announce in their run info: the package's.
file(READ package.xml PACKAGE_XML)
string(REGEX MATCH "<version>([^<]+)</version>" _ "${PACKAGE_XML}")
set(VDP_VERSION "${CMAKE_MATCH_1}")

# native_node(NAME [SOURCE ...]): an executable of src/NAME.c and the sources named.
function(native_node name)
  add_executable(${name} src/${name}.c ${ARGN})
  target_compile_definitions(${name} PRIVATE VDP_VERSION="${VDP_VERSION}")
  target_include_directories(${name} PRIVATE ${ROS_INCLUDE_DIRS})
  target_link_directories(${name} PRIVATE "${ROS_PREFIX}/lib")
  # -ffp-contract=off: no fused multiply-add, so that the law's floating point is the
  # same operations in the same order as Python's, bit for bit.
  target_compile_options(${name} PRIVATE -Wall -Wextra -ffp-contract=off)
  target_link_options(${name} PRIVATE -Wl,--disable-new-dtags -Wl,--no-as-needed)
  target_link_libraries(${name} PRIVATE Python3::Python rcl rcl_yaml_param_parser rcutils
                        rmw rosidl_runtime_c ${MESSAGE_LIBRARIES} m)
  install(TARGETS ${name} DESTINATION lib/${PROJECT_NAME})
endfunction()

native_node(native_controller)
native_node(native_plant src/rcl_node.c)
native_node(pingpong src/rcl_node.c)

install(FILES package.xml DESTINATION share/${PROJECT_NAME})
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/ament_index_marker" "")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/ament_index_marker"
        DESTINATION share/ament_index/resource_index/packages RENAME ${PROJECT_NAME})
# colcon.pkg names these hooks: the install prefix on AMENT_PREFIX_PATH, as an ament
# package's own would put it.
install(FILES hook/ament_prefix_path.dsv hook/ament_prefix_path.sh
        DESTINATION share/${PROJECT_NAME}/hook)
