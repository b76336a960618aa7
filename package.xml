<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<package format="1" xmlns="https://wiki.freecad.org/Package_Metadata">
  <name>MoldTools</name>
  <description>Designs the multi-part 3D-printed mold and dissolvable core for casting a silicone paediatric tracheo-bronchial tree from a CT lumen mesh and its centerline.</description>
  <version>0.1.0</version>
  <date>2026-12-13</date>
  <maintainer email="moldtools@users.noreply.github.com">MoldTools maintainers</maintainer>
  <license>LGPL-2.1-or-later</license>
  <url type="readme">README.md</url>
  <icon>resources/icons/MoldTools.svg</icon>
  <freecadmin>0.20.0</freecadmin>
  <pythonmin>3.11</pythonmin>
  <depend type="python">numpy</depend>
  <depend type="python">scipy</depend>
  <depend type="python">manifold3d</depend>
  <depend type="python">scikit-image</depend>
  <depend type="python">triangle</depend>
  <depend type="python">cadquery</depend>
  <tag>medical</tag>
  <tag>mold</tag>
  <tag>airway</tag>
  <content>
    <workbench>
      <name>MoldTools</name>
      <classname>MoldToolsWorkbench</classname>
      <subdirectory>./</subdirectory>
      <icon>resources/icons/MoldTools.svg</icon>
      <freecadmin>0.20.0</freecadmin>
    </workbench>
  </content>
</package>
