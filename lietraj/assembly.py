"""A fixed sparse Jacobian: blocks declare their entries once, evaluations write values in place.

Each block is a set of global rows and columns with a local boolean pattern.
The assembler owns the global ordering (CSR: by row, then column), checks that
no (row, col) appears twice and that no row is empty, and gives each block the
positions of its entries in the one data array.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass
class Block:
    """Entries of one block: ``positions`` in the data array, ``flat`` indices into the local dense block."""

    positions: np.ndarray
    flat: np.ndarray
    shape: tuple[int, int]

    def write(self, data: np.ndarray, values: np.ndarray) -> None:
        """Copy the pattern's entries of the dense (rows, cols) ``values`` into ``data``."""
        data[self.positions] = values.ravel()[self.flat]


class SparsePattern:
    """Collects blocks, then freezes into one CSR structure of shape (m, n)."""

    def __init__(self, n_rows: int, n_cols: int):
        self.shape = (n_rows, n_cols)
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self._blocks: list[Block] = []
        self._count = 0
        self.rows = self.cols = self.indptr = None

    def add(self, rows: np.ndarray, cols: np.ndarray, mask: np.ndarray | None = None) -> Block:
        """Declare entries rows x cols (where ``mask`` is true); returns the block to write through."""
        rows, cols = np.asarray(rows), np.asarray(cols)
        local = np.ones((rows.size, cols.size), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if local.shape != (rows.size, cols.size):
            raise ValueError(f"mask shape {local.shape} does not match block ({rows.size}, {cols.size})")
        r, c = np.nonzero(local)
        self._rows.append(rows[r])
        self._cols.append(cols[c])
        block = Block(np.arange(self._count, self._count + r.size), np.ravel_multi_index((r, c), local.shape), local.shape)
        self._count += r.size
        self._blocks.append(block)
        return block

    def freeze(self) -> None:
        """Sort entries into CSR order, remap every block, and check duplicates and empty rows."""
        rows = np.concatenate(self._rows) if self._rows else np.zeros(0, dtype=int)
        cols = np.concatenate(self._cols) if self._cols else np.zeros(0, dtype=int)
        order = np.lexsort((cols, rows))
        rows, cols = rows[order], cols[order]
        duplicate = (np.diff(rows) == 0) & (np.diff(cols) == 0)
        if duplicate.any():
            i = int(np.flatnonzero(duplicate)[0])
            raise AssertionError(f"Jacobian entry ({rows[i]}, {cols[i]}) declared twice")
        counts = np.bincount(rows, minlength=self.shape[0])
        if (counts == 0).any():
            raise AssertionError(f"Jacobian rows {np.flatnonzero(counts == 0)[:10]} are structurally empty")
        where = np.empty_like(order)
        where[order] = np.arange(order.size)
        for block in self._blocks:
            block.positions = where[block.positions]
        self.rows, self.cols = rows.astype(np.int32), cols.astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self._rows = self._cols = []

    @property
    def nnz(self) -> int:
        return int(self.rows.size)

    def csr(self, data: np.ndarray) -> sp.csr_matrix:
        """The matrix with these values, sharing the fixed structure."""
        return sp.csr_matrix((data, self.cols, self.indptr), shape=self.shape)
