"""toonstudio: turn-around drawings in, an editable NURBS character out (the TOON approach)."""

__version__ = "0.1.0"
