"""Frozen dataclasses built without their ``__init__``: the plant's and the sensor model's
output, one instance per sample.

A frozen dataclass's ``__init__`` sets every field through ``object.__setattr__``; on an output
built every sample that is measurable time. :meth:`FieldsWithoutInit.of_fields` fills the
instance's ``__dict__`` at once instead; the result equals ``cls(**values)``. No ROS imports.
"""

from __future__ import annotations

from typing import Any, Self


class FieldsWithoutInit:
    """Base of a frozen dataclass that is also built by :meth:`of_fields`."""

    @classmethod
    def of_fields(cls, **values: Any) -> Self:
        """The instance with exactly these fields, built without the frozen dataclass's
        __init__ (an object.__setattr__ per field, once per sample); equal to cls(**values)."""
        obj = object.__new__(cls)
        obj.__dict__.update(values)
        return obj
