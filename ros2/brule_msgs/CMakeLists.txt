cmake_minimum_required(VERSION 3.8)
project(brule_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

# Keep this list equal to the files in msg/ (a brule crate test checks it).
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ExecutorState.msg"
  "msg/LandmarkArray.msg"
  "msg/PlanInfo.msg"
  "msg/TagDetection.msg"
  "msg/WatchdogEvent.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
