"""Named flat-vector layouts shared by the CasADi derivation, the generated C and Python.

A CasADi function (and its generated C) takes a few flat double vectors; a Layout names the
slices of one such vector so that Python packs, and the derivation unpacks, the same offsets.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Layout:
    """Ordered (name, size) fields of one flat vector."""

    fields: tuple[tuple[str, int], ...]

    @property
    def size(self) -> int:
        return sum(n for _, n in self.fields)

    def slices(self) -> dict[str, slice]:
        out: dict[str, slice] = {}
        i = 0
        for name, n in self.fields:
            out[name] = slice(i, i + n)
            i += n
        return out

    def index(self, name: str) -> int:
        """Offset of a scalar (or the first element of a vector) field."""
        return self.slices()[name].start

    def unpack(self, vec):
        """Split a vector (numpy array or CasADi SX/MX column) into named pieces.

        Scalars come back as scalars (1x1), vectors as columns.
        """
        out = {}
        for name, sl in self.slices().items():
            out[name] = vec[sl.start] if sl.stop - sl.start == 1 else vec[sl]
        return out

    def names(self) -> list[str]:
        """One label per element (vector fields get [i] suffixes), for docs and diagnostics."""
        labels = []
        for name, n in self.fields:
            labels.extend([name] if n == 1 else [f"{name}[{i}]" for i in range(n)])
        return labels
