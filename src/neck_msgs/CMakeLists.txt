cmake_minimum_required(VERSION 3.8)
project(neck_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/MuscleActivations.msg"
  "msg/SteadyStateComparison.msg"
  "msg/RecorderStatus.msg"
  "msg/ExperimentStep.msg"
  "msg/PublishedCounts.msg"
  "srv/ComputeMvc.srv"
  "srv/StepSimulation.srv"
  "srv/RunUntil.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
