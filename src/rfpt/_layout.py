"""Flat array layouts declared once, as data.

Compiled code reads parameters and states from flat float64 arrays at integer offsets.  A
``Layout`` lists the fields in order with their widths; the integer constants numba needs,
the names of every entry, the sizes and the C struct order are all derived from it, so Python,
the C header and the docs share one source.

>>> P = Layout(("variant", 1), ("gains", 5), ("dt", 1))
>>> P.offset("gains"), P.offset("dt"), P.size
(1, 6, 7)
>>> P.entry_names()[1:3]
['gains[0]', 'gains[1]']
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["Layout"]


class Layout:
    """An ordered set of named fields of given widths in a flat array.

    Parameters
    ----------
    *fields : (name, width)
        In array order; ``width`` >= 1 entries each.
    start : int
        Offset of the first field (e.g. after a diagnostics block).
    """

    def __init__(self, *fields: tuple[str, int], start: int = 0) -> None:
        self.start = int(start)
        self._offsets: dict[str, int] = {}
        self._widths: dict[str, int] = {}
        pos = self.start
        for name, width in fields:
            if name in self._offsets:
                raise ValueError(f"layout field {name!r} declared twice")
            if not (isinstance(width, int) and width >= 1):
                raise ValueError(f"layout field {name!r}: width must be an integer >= 1, "
                                 f"got {width!r}")
            self._offsets[name] = pos
            self._widths[name] = width
            pos += width
        self.end = pos

    @property
    def size(self) -> int:
        """Number of entries from ``start`` to the end."""
        return self.end - self.start

    @property
    def fields(self) -> list[str]:
        """Field names in array order."""
        return list(self._offsets)

    def offset(self, name: str) -> int:
        """Offset of the first entry of field ``name``."""
        return self._offsets[name]

    def width(self, name: str) -> int:
        """Number of entries of field ``name``."""
        return self._widths[name]

    def offsets(self, *names: str) -> tuple[int, ...]:
        """Offsets of several fields, for module constants: ``A, B = L.offsets("a", "b")``."""
        return tuple(self._offsets[n] for n in names)

    def slice(self, name: str) -> slice:
        """The slice of field ``name`` in the flat array."""
        o = self._offsets[name]
        return slice(o, o + self._widths[name])

    def entry_names(self) -> list[str]:
        """One name per entry: ``field`` for width 1, ``field[i]`` otherwise."""
        out: list[str] = []
        for name, width in self._widths.items():
            out.extend([name] if width == 1 else [f"{name}[{i}]" for i in range(width)])
        return out

    def constants(self, prefix: str) -> dict[str, int]:
        """``{PREFIX_FIELD: offset}`` for every field (for the C header and the docs)."""
        return {f"{prefix}{name.upper()}": o for name, o in self._offsets.items()}

    def items(self) -> Iterable[tuple[str, int, int]]:
        """``(name, offset, width)`` in array order."""
        return ((n, self._offsets[n], self._widths[n]) for n in self._offsets)
