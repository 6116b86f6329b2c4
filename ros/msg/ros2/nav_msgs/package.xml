<?xml version="1.0"?>
<!-- The subset of the upstream package that denmpc-ros uses (see ../../README.md). -->
<package format="3">
  <name>nav_msgs</name>
  <version>0.0.0</version>
  <description>Subset of the upstream nav_msgs message definitions.</description>
  <maintainer email="denmpc@example.invalid">denmpc developers</maintainer>
  <license>BSD</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
</package>
