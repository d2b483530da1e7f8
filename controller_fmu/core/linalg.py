"""Tiny dense linear algebra on lists of lists.

The controller core runs inside an FMU in hosts that may have only a bare Python
interpreter, so it cannot depend on numpy. The observer is 3x3 and the predictor
2x2; these few helpers are all it needs.
"""

from operator import mul


def dot(row, column):
    """The products row[k] * column[k] (two sequences of one length) added one by one from
    0.0 in index order k, as the C twins add them. Not ``sum()``: from CPython 3.12 on it
    compensates its rounding errors, and the gains would then depend on the interpreter."""
    total = 0.0
    for product in map(mul, row, column):
        total += product
    return total


def matmul(a, b):
    """Matrix product a @ b: element (i, j) is ``dot`` of row i of a and column j of b."""
    n = len(b)
    if any(len(row) != n for row in a):
        raise ValueError(f"matmul: rows of {[len(r) for r in a]} elements against {n} rows")
    columns = list(zip(*b, strict=True))
    return [[dot(row, column) for column in columns] for row in a]


def transpose(a):
    return [list(row) for row in zip(*a, strict=True)]


def add(a, b):
    return [[x + y for x, y in zip(ra, rb, strict=True)] for ra, rb in zip(a, b, strict=True)]


def sub(a, b):
    return [[x - y for x, y in zip(ra, rb, strict=True)] for ra, rb in zip(a, b, strict=True)]


def scale(a, s):
    return [[x * s for x in row] for row in a]


def identity(n):
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
