<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>brule_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages of the brule robot stack (tag detections, plan, executor state, watchdog events,
    landmark estimates), as written to its run logs and published by `brule run`. The
    definitions are the same text as the schemas the brule crate embeds in its MCAP logs
    (src/msgs/brule_msgs.rs; a crate test checks that they agree).
  </description>
  <maintainer email="brule@example.invalid">brule maintainers</maintainer>
  <license>MIT OR Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
