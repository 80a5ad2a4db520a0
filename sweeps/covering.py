"""Binary covering arrays and the two-level designs of the sensitivity analysis.

A covering array CA(N; t, k, 2) is an N x k array of 0/1 in which every choice of t columns
shows each of the 2^t patterns in at least one row. The sensitivity design (paper §V-C,
Table III) trains once per row, a column per hyperparameter, 0 = its low and
1 = its high level: with t = 3 every interaction of up to three hyperparameters is tried, in
17 runs for GAIL's k = 15 where the full factorial takes 32 768. `design(k)` is what the
protocol runs: the full 2^k factorial for k <= t + 1 (at most 16 runs), else a covering array.

    python -m sweeps.covering k=12 strength=3      # the rows, one per line, as 0/1 digits

Everything here is computed, deterministically, on the spot (the authors' reference
implementation downloaded NIST's arrays at run time):
- t = 2: Katona / Kleitman-Spencer. The columns are distinct words of length N with a leading 0
  and ceil(N/2) ones: any two such words overlap and both have the leading 0, so together they
  show all four patterns. Optimal: C(N-1, ceil(N/2)) columns is the most N rows can hold.
- t = 3, in three steps:
  1. cyclic: the n cyclic shifts of a starter word of length n >= k, plus the all-zero row (and
     the all-one row). The starter is the smallest word that works, found by exhaustive search
     (n <= 17). Shifting maps column triples onto each other, so only the triples through
     column 0 need checking. n = 11 finds a shift of Paley's quadratic-character word mod 11
     (CA(12; 3, 11, 2), the Plackett-Burman design), n = 16 the word 0000101101110111 of
     Sloane's 1993 table (CA(17; 3, 16, 2)).
  2. doubling, for k > 17 (Roux): [[A, A], [B, 1 - B]] with A of strength 3 and B of strength 2
     on ceil(k/2) columns covers 2 ceil(k/2) columns.
  3. local search, for k <= 16, while the array is larger than the smallest size reported for
     its k (`BEST_KNOWN_T3`; below it a search would only spend its budget): one row fewer,
     the array without its last row (later attempts: random rows), repaired by a tabu walk
     (pick an uncovered tuple, write it into the row where that uncovers the fewest others),
     seeds 0, 1, ... with a fixed step budget each. It reaches CA(15; 3, 12, 2),
     CA(16; 3, 13..14, 2), and 8 and 10 rows for k = 4 and 5.
Every array is checked for full coverage before it is returned.
"""
from __future__ import annotations

import functools
import itertools
import math
import random
import sys

import numpy as np

CYCLIC_MAX = 17       # longest starter word searched exhaustively (2^17 words)
SEARCH_STEPS = 2000   # tabu-walk steps per attempt at a smaller array
SEARCH_RESTARTS = 6   # attempts per size (seeds 0..5) before the search gives up
# the smallest N of a CA(N; 3, k, 2) reported for k <= 16 (Sloane 1993, Colbourn's covering
# array tables), where the local search stops; 8, 10 and 12 are optimal (N >= 2 CAN(2, k-1, 2))
BEST_KNOWN_T3 = {4: 8, 5: 10, **{k: 12 for k in range(6, 12)}, 12: 15, 13: 16, 14: 16,
                 15: 17, 16: 17}


class CoveringError(ValueError):
    """A request no covering array can meet (bad k or strength)."""


# ------------------------------------------------------------------------------ designs
def full_factorial(k: int) -> np.ndarray:
    """All 2^k rows, counting in binary: row i holds the bits of i, column 0 the highest."""
    if k < 1:
        raise CoveringError(f"k={k} must be >= 1")
    return ((np.arange(2 ** k)[:, None] >> np.arange(k - 1, -1, -1)) & 1).astype(np.int8)


def design(k: int, strength: int = 3) -> tuple[np.ndarray, str]:
    """The rows of a two-level design over k factors and its name: the full factorial when
    k <= strength + 1, else a covering array of that strength."""
    _check(k, strength, least=1)
    if k <= strength + 1:
        return full_factorial(k), "factorial"
    return covering_array(k, strength), f"covering t={strength}"


@functools.lru_cache(maxsize=None)
def _covering_array(k: int, strength: int) -> np.ndarray:
    if strength == 2:
        a = _katona(k)
    elif k <= CYCLIC_MAX:
        a = _shrink(_cyclic(k))
    else:
        a = _doubled(k)
    missing = uncovered(a, strength)
    if missing:
        raise RuntimeError(f"covering array construction bug: k={k}, t={strength} misses "
                           f"{missing[:3]}")
    a.setflags(write=False)
    return a


def covering_array(k: int, strength: int = 3) -> np.ndarray:
    """An N x k array of 0/1 (int8) in which every `strength` columns show all 2^strength
    patterns. Strengths 2 and 3; k = strength gives the full factorial. The same (k, strength)
    always gives the same rows (cached: do not write into them)."""
    _check(k, strength, least=strength)
    if k == strength:
        return full_factorial(k)
    return _covering_array(k, strength)


def _check(k, strength, least: int) -> None:
    if isinstance(strength, bool) or strength not in (2, 3):
        raise CoveringError(f"strength={strength} is not supported (only 2 and 3; the "
                            f"sensitivity design uses 3)")
    if isinstance(k, bool) or not isinstance(k, int) or k < least:
        raise CoveringError(f"k={k} must be an integer >= {least}"
                            + (" (= strength)" if least == strength else ""))


def uncovered(a: np.ndarray, strength: int) -> list[tuple[tuple[int, ...], int]]:
    """(columns, pattern) pairs no row shows; the pattern as an integer, first column highest."""
    a = np.asarray(a, dtype=np.int64)
    weights = 1 << np.arange(strength - 1, -1, -1)
    out = []
    for cols in itertools.combinations(range(a.shape[1]), strength):
        seen = np.zeros(1 << strength, bool)
        seen[a[:, cols] @ weights] = True
        out += [(cols, int(p)) for p in np.flatnonzero(~seen)]
    return out


# ------------------------------------------------------------------------ strength 2
def _katona(k: int) -> np.ndarray:
    n = 4
    while math.comb(n - 1, -(-n // 2)) < k:
        n += 1
    cols = [[0] + [1 if i in ones else 0 for i in range(n - 1)]
            for ones in itertools.combinations(range(n - 1), -(-n // 2))]
    return np.array(cols[:k], dtype=np.int8).T.copy()


# ------------------------------------------------------------------------ strength 3
@functools.lru_cache(maxsize=None)
def _cyclic_starter(n: int, constant_rows: int) -> int | None:
    """The smallest word w of n bits whose n cyclic shifts, with the all-zero row
    (constant_rows = 1) or the all-zero and all-one rows (2), cover all triples; None if none.
    Shift s of w holds bit (s + j) mod n of w in column j. Words are tried 4096 at a time."""
    given = 0x01 | (0x80 if constant_rows == 2 else 0)  # patterns 000 (and 111) for free
    pairs = list(itertools.combinations(range(1, n), 2))  # the triples (0, a, b) up to shifts
    for first in range(1, 2 ** n, 4096):
        words = np.arange(first, min(first + 4096, 2 ** n), dtype=np.int64)
        bits = ((words[None, :] >> np.arange(n)[:, None]) & 1).astype(np.uint8)  # (n, words)
        ok = np.ones(len(words), bool)
        for a, b in pairs:
            seen = np.zeros(len(words), np.uint8)
            for s in range(n):
                code = (bits[s] << 2) | (bits[(s + a) % n] << 1) | bits[(s + b) % n]
                seen |= np.left_shift(np.uint8(1), code)
            ok &= (seen | given) == 0xFF
            if not ok.any():
                break
        if ok.any():
            return int(words[np.argmax(ok)])
    return None


def _cyclic(k: int) -> np.ndarray:
    """The smallest cyclic array (n shifts + 1 or 2 constant rows) with n >= k columns,
    cut to k columns."""
    best = None
    for n in range(k, CYCLIC_MAX + 1):
        for c in (1, 2):
            if best is not None and n + c >= best[0] + best[1]:
                break
            w = _cyclic_starter(n, c)
            if w is not None:
                best = (n, c, w)
    if best is None:
        raise CoveringError(f"no cyclic covering array with {k} <= n <= {CYCLIC_MAX} columns")
    n, c, w = best
    shifts = [[(w >> ((s + j) % n)) & 1 for j in range(k)] for s in range(n)]
    return np.array(shifts + [[0] * k] + [[1] * k] * (c - 1), dtype=np.int8)


def _doubled(k: int) -> np.ndarray:
    h = -(-k // 2)
    a, b = covering_array(h, 3), covering_array(h, 2)
    return np.block([[a, a], [b, 1 - b]])[:, :k].astype(np.int8)


def _shrink(a: np.ndarray) -> np.ndarray:
    """Smaller strength-3 arrays by local search, down to the best size known for this k."""
    target = BEST_KNOWN_T3.get(a.shape[1], len(a))
    while len(a) > target:
        for seed in range(SEARCH_RESTARTS):
            rng = random.Random(seed)
            start = a[:-1] if seed == 0 else np.array(
                [[rng.randrange(2) for _ in range(a.shape[1])] for _ in range(len(a) - 1)])
            found = _repair(start, 3, rng, SEARCH_STEPS)
            if found is not None:
                a = found
                break
        else:
            break
    return a


def _repair(a: np.ndarray, t: int, rng: random.Random, steps: int) -> np.ndarray | None:
    """Tabu walk from `a` to an array of the same size covering all t-tuples, or None.

    Each step draws an uncovered (columns, pattern) and writes the pattern into the row where
    that uncovers the fewest other tuples (ties drawn at random); a cell just changed stays
    put for one step. Counts of every pattern of every column t-set are kept up to date."""
    a = np.array(a, dtype=np.int64)
    n, k = a.shape
    sets = np.array(list(itertools.combinations(range(k), t)), dtype=np.int64)  # (T, t)
    idx = np.arange(len(sets))
    weight = np.zeros((k, len(sets)), np.int64)  # weight[c, j]: value of column c's bit in set j
    for pos in range(t):
        weight[sets[:, pos], idx] = 1 << (t - 1 - pos)
    pat = a @ weight                                            # (n, T) pattern of each row
    count = np.zeros((len(sets), 1 << t), np.int64)
    np.add.at(count, (np.broadcast_to(idx, pat.shape), pat), 1)
    missing = int((count == 0).sum())
    frozen_until = np.full((n, k), -1)
    bitpos = np.arange(t - 1, -1, -1)
    for step in range(steps):
        if missing == 0:
            return a.astype(np.int8)
        holes = np.flatnonzero(count.ravel() == 0)
        j, p = divmod(int(holes[rng.randrange(len(holes))]), 1 << t)
        cols = sets[j]
        diff = ((p >> bitpos) & 1)[None, :] - a[:, cols]        # (n, t) cell changes per row
        new = pat + diff @ weight[cols]
        moved = new != pat
        delta = ((moved & (count[idx, pat] == 1)).sum(1)        # tuples the move uncovers
                 - (moved & (count[idx, new] == 0)).sum(1))     # tuples it covers
        frozen = ((diff != 0) & (frozen_until[:, cols] >= step)).any(1)
        delta[frozen] = np.iinfo(np.int64).max
        choice = np.flatnonzero(delta == delta.min())
        r = int(choice[rng.randrange(len(choice))])
        if frozen[r]:
            continue
        m = moved[r]
        np.subtract.at(count, (idx[m], pat[r, m]), 1)
        np.add.at(count, (idx[m], new[r, m]), 1)
        pat[r] = new[r]
        frozen_until[r, cols[diff[r] != 0]] = step + 1
        a[r, cols] = (p >> bitpos) & 1
        missing += int(delta[r])
    return a.astype(np.int8) if missing == 0 else None


# ---------------------------------------------------------------------------------- CLI
USAGE = "usage: python -m sweeps.covering k=<columns> [strength=3]"


def main(argv: list[str]) -> int:
    if {"-h", "--help"} & set(argv):
        print(f"{USAGE}\n\nPrints the rows (0/1 digits) of a strength-t binary covering array "
              f"over k columns: the full factorial for k <= t + 1, else the array this project "
              f"builds offline and verifies for full t-way coverage.")
        return 0
    args = {}
    for a in argv:
        key, eq, value = a.partition("=")
        if not eq or key not in ("k", "strength"):
            print(f"error: {a!r} is not an argument; {USAGE}", file=sys.stderr)
            return 2
        try:
            args[key] = int(value)
        except ValueError:
            print(f"error: {key}={value!r} must be an integer; {USAGE}", file=sys.stderr)
            return 2
    if "k" not in args:
        print(f"error: k is missing; {USAGE}", file=sys.stderr)
        return 2
    try:
        rows = covering_array(args["k"], args.get("strength", 3))
    except CoveringError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print("\n".join("".join(map(str, r)) for r in rows.tolist()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
