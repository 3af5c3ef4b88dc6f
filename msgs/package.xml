<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>granular_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages of the granular-mechanics testbed: wall-force commands, particle
    states, contacts, walls, macroscopic observables, alerts and the run
    description. The same msg/*.msg files generate the Rust types (crate
    granular-msgs, nodes/granular_msgs) and, through rosidl, the C/C++/Python
    types used by rclpy.
  </description>
  <maintainer email="granular-testbed@example.com">Granular testbed maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
