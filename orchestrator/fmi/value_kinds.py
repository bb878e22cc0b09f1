"""The variable types the master connects and records, and the fmi2Get/fmi2Set
functions that carry each (its kind): an Enumeration travels as an
fmi2Integer, a Boolean as an fmi2Boolean (a C int). String variables are
neither connected nor recorded."""

from __future__ import annotations

from ctypes import c_double, c_int

#: variable type -> kind, the X of the fmi2GetX/fmi2SetX functions that carry it
KIND = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}

#: the C element type of each kind's value arrays
C_TYPE = {"Real": c_double, "Integer": c_int, "Boolean": c_int}

#: for messages: "Real, Integer, Enumeration and Boolean"
PASSED_TYPES = f"{', '.join(list(KIND)[:-1])} and {list(KIND)[-1]}"
