"""CLR3D workstation (PySide6). It only drives :mod:`clr3d_core`; it never computes geometry."""
