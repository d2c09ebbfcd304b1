# hsmm_teleop: an ament_cmake package that builds the Rust workspace it lives in
# with cargo and installs what a ROS 2 user runs:
#   lib/hsmm_teleop/{operator_node,remote_node,hsmm}   (ros2 run hsmm_teleop …)
#   share/hsmm_teleop/launch/teleop.launch.py           (ros2 launch hsmm_teleop …)
#   share/hsmm_teleop/config/*.yaml                     (the parameter files)
#
# Options (colcon build --cmake-args -D…):
#   HSMM_CARGO_PROFILE   release (default) or debug: cargo's --release, or its dev
#                        profile (target/debug).
#   HSMM_CARGO_TARGET_DIR  cargo's target directory; default: $CARGO_TARGET_DIR, else
#                        the repository's target/, so a colcon build reuses what
#                        `cargo build` already compiled (and the other way round).
cmake_minimum_required(VERSION 3.8)
project(hsmm_teleop NONE)

find_package(ament_cmake REQUIRED)

get_filename_component(HSMM_REPO "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
if(NOT EXISTS "${HSMM_REPO}/Cargo.toml")
  message(FATAL_ERROR "hsmm_teleop: no Cargo.toml in ${HSMM_REPO}: the package must stay at "
    "ros2/hsmm_teleop inside the hsmm-teleop repository")
endif()

set(HSMM_CARGO_PROFILE "release" CACHE STRING "cargo profile: release or debug")
set_property(CACHE HSMM_CARGO_PROFILE PROPERTY STRINGS release debug)
if(HSMM_CARGO_PROFILE STREQUAL "release")
  set(_profile_flag "--release")
elseif(HSMM_CARGO_PROFILE STREQUAL "debug")
  set(_profile_flag "")
else()
  message(FATAL_ERROR "hsmm_teleop: HSMM_CARGO_PROFILE is '${HSMM_CARGO_PROFILE}': use release or debug")
endif()

if(DEFINED ENV{CARGO_TARGET_DIR} AND NOT "$ENV{CARGO_TARGET_DIR}" STREQUAL "")
  set(_default_target "$ENV{CARGO_TARGET_DIR}")
else()
  set(_default_target "${HSMM_REPO}/target")
endif()
set(HSMM_CARGO_TARGET_DIR "${_default_target}" CACHE PATH "cargo's target directory")

find_program(CARGO cargo HINTS "$ENV{CARGO_HOME}/bin" "$ENV{HOME}/.cargo/bin")
if(NOT CARGO)
  message(FATAL_ERROR "hsmm_teleop: cargo not found (PATH, $CARGO_HOME/bin, ~/.cargo/bin): "
    "install Rust (https://rustup.rs) first")
endif()

set(_bins operator_node remote_node hsmm)
set(_out "${HSMM_CARGO_TARGET_DIR}/${HSMM_CARGO_PROFILE}")
# Always run: cargo decides what is out of date (a no-op build takes about a second).
# Without PKG_CONFIG_PATH: a sourced ROS 2 sets it (Cyclone DDS's .pc files, no
# OpenSSL), and openssl-sys reruns its build script, and so rebuilds rustdds and
# everything above it, whenever it changes; without it this build and a plain
# `cargo build` in a shell share target/ instead of rebuilding each other's.
add_custom_target(cargo_build ALL
  COMMAND ${CMAKE_COMMAND} -E env --unset=PKG_CONFIG_PATH
          "CARGO_TARGET_DIR=${HSMM_CARGO_TARGET_DIR}"
          ${CARGO} build --locked ${_profile_flag}
          -p operator_node -p remote_node -p hsmm --bins
  WORKING_DIRECTORY "${HSMM_REPO}"
  COMMENT "cargo build ${_profile_flag} (target ${HSMM_CARGO_TARGET_DIR})"
  USES_TERMINAL
  VERBATIM)

foreach(_bin IN LISTS _bins)
  install(PROGRAMS "${_out}/${_bin}" DESTINATION lib/${PROJECT_NAME})
endforeach()
install(DIRECTORY "${HSMM_REPO}/config/" DESTINATION share/${PROJECT_NAME}/config
  FILES_MATCHING PATTERN "*.yaml")
install(FILES launch/teleop.launch.py DESTINATION share/${PROJECT_NAME}/launch)
# Where the checkout is: the launch file's with_sim:=true starts the test world's
# simulator from it (tests/world, .venv).
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/repository" "${HSMM_REPO}\n")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/repository" DESTINATION share/${PROJECT_NAME})

ament_package()
