"""A fixed sparse Jacobian: blocks declare their entries once, evaluations write values in place.

Each block is a set of global rows and columns with a local boolean pattern,
and optionally a constant value, written once into the data array that
:meth:`SparsePattern.new_data` makes. The assembler owns the global ordering
(CSR: by row, then column), checks that no (row, col) appears twice and that no
row is empty, and gives each block the positions of its entries in the one
data array.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass
class Block:
    """``count`` blocks of one local pattern, stored contiguously: data[start:stop] holds their entries,
    block after block, each in the order of ``flat`` (indices into a local dense (rows, cols) block)."""

    start: int
    count: int
    flat: np.ndarray
    shape: tuple[int, int]

    @property
    def stop(self) -> int:
        return self.start + self.count * self.flat.size

    def write(self, data: np.ndarray, values: np.ndarray, first: int = 0) -> None:
        """Copy the pattern's entries of dense ``values`` (c, rows, cols) into blocks first .. first + c
        of ``data`` (default all of them): one slice."""
        count, size = len(values), self.flat.size
        dense = values.reshape(count, -1)
        target = data[self.start + first * size : self.start + (first + count) * size].reshape(count, -1)
        if size == dense.shape[1]:
            target[...] = dense
        else:
            np.take(dense, self.flat, axis=1, out=target)

    def entries(self, blocks: np.ndarray) -> np.ndarray:
        """(len(blocks), entries per block): the positions in data of these blocks' entries."""
        return self.start + np.asarray(blocks)[:, None] * self.flat.size + np.arange(self.flat.size)

    def subtract(self, data: np.ndarray, values: np.ndarray, entries: np.ndarray) -> None:
        """Subtract the pattern's entries of dense ``values`` (c, rows, cols) from the blocks at ``entries``."""
        dense = values.reshape(len(values), -1)
        data[entries] -= dense if self.flat.size == dense.shape[1] else dense[:, self.flat]

    def gather(self, items: np.ndarray, source_shape: tuple[int, int], offset: tuple[int, int] = (0, 0),
               transposed: bool = False) -> Gather:
        """Read block i's entry (r, c) from ``source[items[i], r + offset[0], c + offset[1]]`` of a
        C-contiguous source (len, *source_shape) (with ``transposed``: from ``source[items[i], c + .., r + ..]``)."""
        r, c = np.unravel_index(self.flat, self.shape)
        r, c = r + offset[0], c + offset[1]
        local = np.ravel_multi_index((c, r) if transposed else (r, c), source_shape)
        items = np.asarray(items, dtype=np.intp)
        if items.shape != (self.count,):
            raise ValueError(f"{items.shape[0]} source items for {self.count} blocks")
        return Gather(self.start, (items[:, None] * (source_shape[0] * source_shape[1]) + local[None, :]).ravel())


@dataclass
class Gather:
    """Entries ``data[start : start + len(index)]`` read straight from ``source.ravel()[index]``: a
    block kind written with one take and no intermediate array."""

    start: int
    index: np.ndarray

    def write(self, data: np.ndarray, source: np.ndarray, negate: bool = False) -> None:
        target = data[self.start : self.start + self.index.size]
        np.take(source.reshape(-1), self.index, out=target)
        if negate:
            np.negative(target, out=target)

    @staticmethod
    def join(parts: list[Gather]) -> Gather:
        """One gather of blocks stored one after the other."""
        for before, after in itertools.pairwise(parts):
            if after.start != before.start + before.index.size:
                raise ValueError("gathers to join must be stored contiguously")
        return Gather(parts[0].start, np.concatenate([p.index for p in parts]))


class SparsePattern:
    """Collects blocks, then freezes into one fixed structure of shape (m, n).

    Entries are stored block by block (COO order, what ``jacobianstructure``
    returns), so that writing a block kind is one slice assignment; :meth:`csr`
    gives the CSR matrix through a permutation computed once.
    """

    def __init__(self, n_rows: int, n_cols: int):
        self.shape = (n_rows, n_cols)
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self._count = 0
        self._constants: list[tuple[Block, np.ndarray]] = []
        self.rows = self.cols = self.indptr = self._csr_order = None

    def add(self, rows: np.ndarray, cols: np.ndarray, mask: np.ndarray | None = None, value: np.ndarray | None = None) -> Block:
        """Declare ``count`` blocks: entries rows[i] x cols[i] where ``mask`` is true.

        ``rows`` is (count, r) or (r,), ``cols`` (count, c) or (c,); ``mask`` is
        the (r, c) local pattern shared by all of them (default dense). A constant
        block gives its dense (r, c) ``value``, shared by all of them.
        """
        rows, cols = np.atleast_2d(rows), np.atleast_2d(cols)
        if rows.shape[0] != cols.shape[0]:
            raise ValueError(f"{rows.shape[0]} row sets but {cols.shape[0]} column sets")
        shape = (rows.shape[1], cols.shape[1])
        local = np.ones(shape, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if local.shape != shape:
            raise ValueError(f"mask shape {local.shape} does not match block {shape}")
        r, c = np.nonzero(local)
        count = rows.shape[0]
        self._rows.append(rows[:, r].ravel())
        self._cols.append(cols[:, c].ravel())
        block = Block(self._count, count, np.ravel_multi_index((r, c), shape), shape)
        self._count = block.stop
        if value is not None:
            self._constants.append((block, np.asarray(value, dtype=float)))
        return block

    def declared_in_rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions in the data array, rows, cols) of the entries declared so far in ``rows`` (before
        :meth:`freeze`): what a block whose values are other blocks' entries combined reads."""
        declared_rows = np.concatenate(self._rows) if self._rows else np.zeros(0, dtype=int)
        declared_cols = np.concatenate(self._cols) if self._cols else np.zeros(0, dtype=int)
        chosen = np.flatnonzero(np.isin(declared_rows, rows))
        return chosen, declared_rows[chosen], declared_cols[chosen]

    def freeze(self) -> None:
        """Fix the structure; check that no (row, col) appears twice and that no row is empty."""
        rows = np.concatenate(self._rows) if self._rows else np.zeros(0, dtype=int)
        cols = np.concatenate(self._cols) if self._cols else np.zeros(0, dtype=int)
        order = np.lexsort((cols, rows))
        sorted_rows, sorted_cols = rows[order], cols[order]
        duplicate = (np.diff(sorted_rows) == 0) & (np.diff(sorted_cols) == 0)
        if duplicate.any():
            i = int(np.flatnonzero(duplicate)[0])
            raise AssertionError(f"Jacobian entry ({sorted_rows[i]}, {sorted_cols[i]}) declared twice")
        counts = np.bincount(rows, minlength=self.shape[0])
        if (counts == 0).any():
            raise AssertionError(f"Jacobian rows {np.flatnonzero(counts == 0)[:10]} are structurally empty")
        self.rows, self.cols = rows.astype(np.int32), cols.astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self._csr_order = order
        self._rows = self._cols = []

    def new_data(self) -> np.ndarray:
        """A data array (nnz,) holding the constant blocks' values (zeros elsewhere)."""
        data = np.zeros(self.nnz)
        for block, value in self._constants:
            if block.count:
                block.write(data, np.broadcast_to(value, (block.count,) + block.shape))
        return data

    @property
    def nnz(self) -> int:
        return int(self.rows.size)

    def csr(self, data: np.ndarray) -> sp.csr_matrix:
        """The matrix with these values as scipy CSR (sorted indices, no duplicates)."""
        order = self._csr_order
        return sp.csr_matrix((data[order], self.cols[order], self.indptr), shape=self.shape)
