"""MoldTools: design the multi-part mold and dissolvable core for casting a silicone
paediatric tracheo-bronchial tree (TBT).

`moldtools.core` is the headless geometry (no FreeCAD), `moldtools.fc` the FreeCAD document
objects, `moldtools.gui` the workbench.
"""

__version__ = "0.1.0"
