"""Named records for compiled code: a Numba ``StructRef`` when compiled, a plain Python object when not.

A record is a set of named arrays and numbers handed to compiled code by reference, so that a call passes one
object instead of tens of arrays. Its type lists its fields (:func:`record_type`); its constructor, a compiled
function, fills them with :func:`new`. With ``NUMBA_DISABLE_JIT=1`` the constructors run as Python and
:func:`new` gives a :class:`Record`, whose attributes the same code sets and reads.

A record whose numbers are fixed when it is made (compiled code reads them, and may write into its arrays) can
instead be declared by a schema, name → :class:`Field`: Python makes it as a named tuple (:func:`tuple_record`,
with :func:`tuple_value` giving every field its declared type), and one compiled call turns the tuple into the
``StructRef`` record of the same fields (:func:`schema_record`), so that neither the fields nor their docs are
written out again for a constructor.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numba import types
from numba.experimental import structref

#: Whether kernels run compiled (``NUMBA_DISABLE_JIT`` unset).
COMPILED = not numba.config.DISABLE_JIT  # type: ignore[attr-defined]

#: Field types: a C-contiguous vector or matrix, and the same of any layout (a view into Pinocchio's ``Data``, a
#: reference sample).
vector = types.float64[::1]
matrix = types.float64[:, ::1]
any_vector = types.float64[:]
any_matrix = types.float64[:, :]


class Record:
    """A record's plain-Python form (``NUMBA_DISABLE_JIT=1``): attributes set by its constructor."""

    def __repr__(self) -> str:
        return f"Record({', '.join(sorted(vars(self)))})"


def record_type(type_class: type, **fields: Any) -> Any:
    """The Numba type of a record of the ``StructRef`` class ``type_class`` with these fields (name → type)."""
    return type_class(list(fields.items()))


def _plain_new(record_type: Any) -> Any:
    """A new, empty record (its constructor sets the fields)."""
    return Record()


#: ``new(RECORD_TYPE)``: a new record of that type, its fields unset (a constructor sets them).
new: Any = structref.new if COMPILED else _plain_new


@dataclass(frozen=True)
class Field:
    """One field of a record's schema.

    Attributes:
        type: Its Numba type: :data:`vector`, :data:`matrix`, ``types.float64``, ``types.int64`` or
            ``types.boolean`` (what :func:`tuple_value` converts to).
        doc: What it holds, with its shape and unit.
    """

    type: Any
    doc: str


def tuple_record(name: str, schema: Mapping[str, Field], module: str) -> Any:
    """The named-tuple class of a read-only record with the fields of ``schema``, in their order.

    Args:
        name: The class's name; ``module`` must bind it under that name (so that it pickles and Numba caches it).
        schema: Field name → :class:`Field`.
        module: The ``__name__`` of the module that binds it.
    """
    record = namedtuple(name, tuple(schema), module=module)  # type: ignore[misc]
    record.__doc__ = f"{name}: " + "; ".join(f"``{key}``: {field.doc}" for key, field in schema.items())
    return record


def schema_record(type_class: type, proxy: type, schema: Mapping[str, Field]) -> Any:
    """The Numba type of a ``StructRef`` record declared by ``schema``, with its compiled constructor and boxing.

    Compiled code makes the record with ``proxy(*values)`` from a named tuple of the same schema
    (:func:`tuple_record`), whose fields are in the schema's order: the record holds the tuple's arrays, not copies.

    Args:
        type_class: The record's registered ``StructRef`` type class.
        proxy: Its ``StructRefProxy`` class (Python's handle on a compiled record).
        schema: Field name → :class:`Field`.
    """
    structref.define_constructor(proxy, type_class, list(schema))  # type: ignore[no-untyped-call]
    structref.define_boxing(type_class, proxy)  # type: ignore[no-untyped-call]
    return record_type(type_class, **{name: field.type for name, field in schema.items()})


def tuple_value(field: Field, value: Any) -> Any:
    """``value`` as the field's type asks, so that every record of a schema has the same Numba type.

    An array already of float64 and in C order is kept, not copied: the record holds the caller's array.

    Raises:
        TypeError: A field type this schema language does not have.
    """
    kind = field.type
    if kind in (vector, matrix):
        return np.ascontiguousarray(value, dtype=np.float64)
    if kind == types.boolean:
        return bool(value)
    if kind == types.int64:
        return int(value)
    if kind == types.float64:
        return float(value)
    raise TypeError(f"a record field of type {kind} is not supported; use vector, matrix, float64, int64 or boolean")
