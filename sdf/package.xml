<?xml version="1.0"?>
<package format="2">
  <name>cybhand_drake</name>
  <version>0.1.0</version>
  <description>Models of the four-fingered CYBHAND-style hand and its grasped objects.</description>
  <maintainer email="cybhand-drake@users.noreply.github.com">cybhand-drake</maintainer>
  <license>BSD-3-Clause</license>
</package>
