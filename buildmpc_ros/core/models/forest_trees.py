"""A random forest's trees as flat NumPy arrays, with a linear regression in every leaf.

:class:`TreeArrays` holds the trees of one fitted forest (children, split feature and
threshold of every node, the coefficients of every leaf) and descends them with NumPy, so a
model loaded from a file predicts bit-identically to the fitted one; :class:`StackedForests`
stacks many forests (all rooms and horizon steps) to descend them in one pass;
:func:`leaf_regressions` flattens a fitted scikit-learn forest and solves the ridge least
squares of every leaf. Used by :class:`buildmpc_ros.core.models.forest.ForestModel`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from buildmpc_ros.core.models.base import require_array

__all__ = ["StackedForests", "TreeArrays", "leaf_regressions"]


@dataclass
class TreeArrays:
    """The trees of one forest as flat arrays (all trees' nodes concatenated).

    Attributes
    ----------
    left, right : (M,) int arrays
        Global index of the children; a leaf points to itself.
    feature : (M,) int array
        Split feature (0 for a leaf).
    threshold : (M,) float array
        Go left when ``float32(x[feature]) <= threshold``.
    roots : (T,) int array
        Root node of each tree.
    leaf_index : (M,) int array
        Row of ``leaf_coef`` of each leaf, -1 for split nodes.
    leaf_coef : (L, p) array
        Coefficients of each leaf's regression on ``X_c``.
    depth : int
        Largest depth of a tree.
    """

    left: np.ndarray
    right: np.ndarray
    feature: np.ndarray
    threshold: np.ndarray
    roots: np.ndarray
    leaf_index: np.ndarray
    leaf_coef: np.ndarray
    depth: int

    @property
    def trees(self) -> int:
        return int(self.roots.shape[0])

    def leaves(self, x_d: np.ndarray) -> np.ndarray:
        """(B, T) global leaf node of each sample in each tree, for ``x_d`` (B, F)."""
        x = np.asarray(x_d, dtype=float).astype(np.float32).astype(np.float64)
        rows = np.arange(x.shape[0])[:, None]
        node = np.broadcast_to(self.roots[None], (x.shape[0], self.trees)).copy()
        for _ in range(self.depth):
            go_left = x[rows, self.feature[node]] <= self.threshold[node]
            node = np.where(go_left, self.left[node], self.right[node])
        return node

    def mean_coef(self, x_d: np.ndarray) -> np.ndarray:
        """(B, p) tree-averaged leaf coefficients for ``x_d`` (B, F)."""
        leaf_rows = self.leaf_index[self.leaves(x_d)]
        return self.leaf_coef[leaf_rows].mean(axis=1)

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {
            f"{prefix}.left": self.left,
            f"{prefix}.right": self.right,
            f"{prefix}.feature": self.feature,
            f"{prefix}.threshold": self.threshold,
            f"{prefix}.roots": self.roots,
            f"{prefix}.leaf_index": self.leaf_index,
            f"{prefix}.leaf_coef": self.leaf_coef,
        }

    @classmethod
    def from_arrays(
        cls, arrays: dict[str, np.ndarray], prefix: str, features: int, coefficients: int
    ) -> TreeArrays:
        """Rebuild and check the arrays; ``ValueError`` for anything that is not a forest."""

        def vector(name: str, kind: str) -> np.ndarray:
            key = f"{prefix}.{name}"
            if key not in arrays:
                raise ValueError(f"model arrays lack {key!r}")
            array = np.asarray(arrays[key])
            if array.ndim != 1:
                raise ValueError(f"array {key!r} must be 1-D, got shape {array.shape}")
            return require_array(arrays, key, array.shape, kind)

        left, right = vector("left", "int"), vector("right", "int")
        feature, threshold = vector("feature", "int"), vector("threshold", "float")
        roots, leaf_index = vector("roots", "int"), vector("leaf_index", "int")
        m = left.shape[0]
        if not (
            m > 0 and right.shape == feature.shape == threshold.shape == leaf_index.shape == (m,)
        ):
            raise ValueError(f"forest {prefix}: node arrays must have one common length")
        coef_key = f"{prefix}.leaf_coef"
        if coef_key not in arrays or np.ndim(arrays[coef_key]) != 2:
            raise ValueError(f"forest {prefix}: leaf_coef must be a 2-D array")
        leaf_coef = require_array(
            arrays, coef_key, (np.shape(arrays[coef_key])[0], coefficients), "float"
        )
        nodes = np.arange(m)
        is_leaf = left == nodes
        if not (np.all((left >= 0) & (left < m)) and np.all((right >= 0) & (right < m))):
            raise ValueError(f"forest {prefix}: child index out of range")
        # Children come after their parent (scikit-learn's depth-first numbering): no cycles.
        if np.any(~is_leaf & ((left <= nodes) | (right <= nodes))) or np.any(
            is_leaf & (right != nodes)
        ):
            raise ValueError(f"forest {prefix}: malformed tree structure")
        if np.any(~is_leaf & ((feature < 0) | (feature >= features))):
            raise ValueError(f"forest {prefix}: split feature out of range")
        if not np.isfinite(threshold).all() or not np.isfinite(leaf_coef).all():
            raise ValueError(f"forest {prefix}: thresholds and coefficients must be finite")
        if np.any(is_leaf & ((leaf_index < 0) | (leaf_index >= leaf_coef.shape[0]))):
            raise ValueError(f"forest {prefix}: leaf without coefficients")
        if roots.size == 0 or np.any((roots < 0) | (roots >= m)):
            raise ValueError(f"forest {prefix}: root index out of range")
        depth = 0
        level = np.unique(roots)
        while True:
            level = level[~is_leaf[level]]
            if level.size == 0:
                break
            depth += 1
            if depth > m:
                raise ValueError(f"forest {prefix}: malformed tree structure")
            level = np.unique(np.concatenate([left[level], right[level]]))
        feature = np.where(is_leaf, 0, feature)
        return cls(left, right, feature, threshold, roots, leaf_index, leaf_coef, depth)


@dataclass
class StackedForests:
    """Many forests' trees as one set of arrays, to be descended in one vectorised pass.

    Owner ``o`` (room i, step k at ``o = i·K + k - 1``) has its own features and trees; the
    leaf coefficients of all owners are zero-padded to the longest.

    Attributes
    ----------
    left, right, feature, threshold : (M,) arrays
        Nodes of all trees, children as global indices.
    roots, owner : (T,) int arrays
        Root node and owner of every tree (trees of an owner are contiguous).
    leaf_row : (M,) int array
        Row of ``leaf_coef`` of each leaf.
    leaf_coef : (L, P) array
    depth : int
    owners : int
    features : int
        Largest feature count of an owner.
    """

    left: np.ndarray
    right: np.ndarray
    feature: np.ndarray
    threshold: np.ndarray
    roots: np.ndarray
    owner: np.ndarray
    leaf_row: np.ndarray
    leaf_coef: np.ndarray
    depth: int
    owners: int
    features: int

    @classmethod
    def build(cls, forests: list[list[TreeArrays]]) -> StackedForests:
        flat = [tree for room in forests for tree in room]
        width = max(t.leaf_coef.shape[1] for t in flat)
        parts: dict[str, list[np.ndarray]] = {k: [] for k in ("l", "r", "f", "t", "root", "o")}
        rows, coefs, nodes, leaves = [], [], 0, 0
        for index, trees in enumerate(flat):
            parts["l"].append(trees.left + nodes)
            parts["r"].append(trees.right + nodes)
            parts["f"].append(trees.feature)
            parts["t"].append(trees.threshold)
            parts["root"].append(trees.roots + nodes)
            parts["o"].append(np.full(trees.trees, index))
            rows.append(np.where(trees.leaf_index >= 0, trees.leaf_index + leaves, -1))
            pad = np.zeros((trees.leaf_coef.shape[0], width))
            pad[:, : trees.leaf_coef.shape[1]] = trees.leaf_coef
            coefs.append(pad)
            nodes += trees.left.size
            leaves += trees.leaf_coef.shape[0]
        return cls(
            left=np.concatenate(parts["l"]),
            right=np.concatenate(parts["r"]),
            feature=np.concatenate(parts["f"]),
            threshold=np.concatenate(parts["t"]),
            roots=np.concatenate(parts["root"]),
            owner=np.concatenate(parts["o"]),
            leaf_row=np.concatenate(rows),
            leaf_coef=np.concatenate(coefs),
            depth=max(t.depth for t in flat),
            owners=len(flat),
            features=int(np.max(np.concatenate(parts["f"]))) + 1,
        )

    def mean_coef(self, x_d: list[np.ndarray] | np.ndarray) -> np.ndarray:
        """(owners, P) tree-averaged leaf coefficients, ``x_d[o]`` the features of owner o
        (a list, or an (owners, F) array zero-padded for owners with fewer features)."""
        if len(x_d) != self.owners:
            raise ValueError(f"need features of {self.owners} owners, got {len(x_d)}")
        if isinstance(x_d, np.ndarray) and x_d.ndim == 2:
            x = x_d
        else:
            width = max(self.features, max(x.size for x in x_d))
            x = np.zeros((self.owners, width))
            for o, values in enumerate(x_d):
                x[o, : values.size] = values
        # The trees compare in float32, as scikit-learn does (see TreeArrays.leaves).
        x = np.ascontiguousarray(x, dtype=np.float32).astype(np.float64).ravel()
        # Each tree reads its owner's row of x: flat index owner * width + feature.
        row_start = self.owner * (x.size // self.owners)
        node = self.roots
        for _ in range(self.depth):
            go_left = x[row_start + self.feature[node]] <= self.threshold[node]
            node = np.where(go_left, self.left[node], self.right[node])
        coef = self.leaf_coef[self.leaf_row[node]]
        counts = np.bincount(self.owner, minlength=self.owners)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        return np.add.reduceat(coef, starts, axis=0) / counts[:, None]


def leaf_regressions(
    forest: Any, x_d: np.ndarray, x_c: np.ndarray, target: np.ndarray, ridge: float
) -> TreeArrays:
    """Flatten a fitted scikit-learn forest and fit the regression of every leaf."""
    estimators = forest.estimators_
    sizes = np.array([e.tree_.node_count for e in estimators])
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    total = int(sizes.sum())
    left = np.concatenate([e.tree_.children_left for e in estimators]).astype(np.int64)
    right = np.concatenate([e.tree_.children_right for e in estimators]).astype(np.int64)
    feature = np.concatenate([e.tree_.feature for e in estimators]).astype(np.int64)
    threshold = np.concatenate([e.tree_.threshold for e in estimators]).astype(np.float64)
    owner = np.repeat(offsets, sizes)
    nodes = np.arange(total)
    is_leaf = left < 0
    left = np.where(is_leaf, nodes, left + owner)
    right = np.where(is_leaf, nodes, right + owner)
    feature = np.where(is_leaf, 0, feature)
    threshold = np.where(is_leaf, 0.0, threshold)

    # Leaf of every sample in every tree, as global node ids.
    leaves = forest.apply(x_d) + offsets[None]
    n, trees = leaves.shape
    p = x_c.shape[1]
    membership = sp.csr_matrix(
        (np.ones(n * trees), (leaves.ravel(), np.repeat(np.arange(n), trees))),
        shape=(total, n),
    )
    outer = (x_c[:, :, None] * x_c[:, None, :]).reshape(n, p * p)
    gram = (membership @ outer).reshape(total, p, p)
    moment = membership @ (x_c * target[:, None])
    count = np.asarray(membership.sum(axis=1)).ravel()
    leaf_nodes = np.flatnonzero(is_leaf)
    penalty = np.ones(p)
    penalty[-1] = 0.0  # the constant is not shrunk
    # Every leaf holds at least one row of the full set (its bootstrap samples are rows of
    # it); the identity term only guards the solve against an empty leaf.
    system = gram[leaf_nodes] + (ridge * count[leaf_nodes])[:, None, None] * np.diag(penalty)
    system += np.where(count[leaf_nodes] == 0, 1.0, 0.0)[:, None, None] * np.eye(p)
    # Tiny absolute ridge keeps the systems regular when ridge = 0 and a column is constant.
    system += 1e-12 * np.eye(p)
    coef = np.linalg.solve(system, moment[leaf_nodes][:, :, None])[:, :, 0]
    leaf_index = np.full(total, -1, dtype=np.int64)
    leaf_index[leaf_nodes] = np.arange(leaf_nodes.size)
    depth = int(max(e.tree_.max_depth for e in estimators))
    return TreeArrays(
        left=left,
        right=right,
        feature=feature,
        threshold=threshold,
        roots=offsets.astype(np.int64),
        leaf_index=leaf_index,
        leaf_coef=coef,
        depth=depth,
    )
