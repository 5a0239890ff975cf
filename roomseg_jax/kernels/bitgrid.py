"""Bit-packed boolean grids and run fills (the building blocks of the wavefront and the labelling).

A grid ``bool[H, W]`` becomes ``uint32[H, Wp]``, ``Wp = ceil(W / 32)``: bit ``j`` of word ``w`` is
column ``32 w + j``. Padding bits past ``W`` are 0 and stay 0 wherever a result is masked by a
packed input (every function here masks by ``passable``).

Reachability along a row run (``reach[i] = passable[i] & (seed[i] | reach[i-1])``) is computed 32
cells per operation: toward higher columns inside a word by the carry of an addition
(``((p + x) ^ p) & p | x``: the carry ripples from each seed to the end of its run), toward lower
columns by a 5-step shift-and-OR (Kogge-Stone), and from word to word by a ``lax.scan`` over the
15 words of a row. Along columns the recurrence is a ``lax.scan`` over rows whose step works on a
whole packed row (sequential: on XLA:CPU far faster than a log-step associative formulation;
docs/DECISIONS.md 2.3).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

WORD = 32
_U = jnp.uint32


def pack(grid) -> jax.Array:
    """bool[H, W] -> uint32[H, ceil(W / 32)]."""
    H, W = grid.shape
    Wp = -(-W // WORD)
    g = jnp.pad(grid.astype(_U), ((0, 0), (0, Wp * WORD - W))).reshape(H, Wp, WORD)
    return jnp.sum(g << jnp.arange(WORD, dtype=_U), axis=-1, dtype=_U)


def unpack(words, W: int) -> jax.Array:
    """uint32[H, Wp] -> bool[H, W]."""
    H, Wp = words.shape
    bits = (words[..., None] >> jnp.arange(WORD, dtype=_U)) & 1
    return bits.reshape(H, Wp * WORD)[:, :W].astype(bool)


def point(H: int, W: int, row, col) -> jax.Array:
    """uint32[H, Wp]: the packed grid holding the single cell (row, col); empty if it is off the grid."""
    on_grid = (row >= 0) & (row < H) & (col >= 0) & (col < W)
    words = jnp.zeros((H, -(-W // WORD)), _U)
    bit = jnp.where(on_grid, _U(1) << (col % WORD).astype(_U), _U(0))
    return words.at[row, col // WORD].set(bit, mode="drop")


def _fill_word_up(x, p, carry):
    """One word: cells reached moving toward higher bits; ``carry`` (0/1) enters at bit 0."""
    x = x | (carry & p & _U(1))
    return (((p + x) ^ p) & p) | x


def _fill_word_down(x, p, carry):
    """One word: cells reached moving toward lower bits; ``carry`` (0/1) enters at bit 31."""
    s, a = x | ((carry << 31) & p), p
    for k in (1, 2, 4, 8, 16):
        s = s | (a & (s >> k))
        a = a & (a >> k)
    return s


def fill_rows(reach, passable):
    """uint32[H, Wp]: ``reach`` grown along every row run of ``passable`` both ways (reach within passable)."""
    r, p = reach.T, passable.T                       # scan over the words of a row

    def up(carry, rp):
        y = _fill_word_up(rp[0], rp[1], carry)
        return y >> 31, y

    def down(carry, rp):
        y = _fill_word_down(rp[0], rp[1], carry)
        return y & _U(1), y

    _, r = jax.lax.scan(up, jnp.zeros_like(r[0]), (r, p))
    _, r = jax.lax.scan(down, jnp.zeros_like(r[0]), (r, p), reverse=True)
    return r.T


def _cols_up(row):
    """Every bit one column toward higher index (carried across words)."""
    lo = jnp.concatenate([jnp.zeros_like(row[..., :1]), row[..., :-1]], axis=-1)   # word w - 1
    return (row << 1) | (lo >> 31)


def _cols_down(row):
    """Every bit one column toward lower index (carried across words)."""
    hi = jnp.concatenate([row[..., 1:], jnp.zeros_like(row[..., :1])], axis=-1)    # word w + 1
    return (row >> 1) | (hi << 31)


def near_cols(row):
    """uint32[..., Wp]: a packed row OR-ed with itself moved one column either way."""
    return row | _cols_up(row) | _cols_down(row)


def sweep_rows(reach, passable, reverse: bool):
    """One pass down (or up) the rows: each row gains the passable cells 8-adjacent to the row before."""
    def step(prev, rp):
        y = rp[0] | (rp[1] & near_cols(prev))
        return y, y

    _, out = jax.lax.scan(step, jnp.zeros_like(reach[0]), (reach, passable), reverse=reverse)
    return out


def dilate8(x):
    """uint32[H, Wp]: the packed cells with a set 8-neighbour (the cell itself not counted).

    A scan over rows: XLA:CPU fuses a whole-grid formulation (row shifts by concatenation) into
    whatever consumes it and recomputes it for every unpacked bit.
    """
    below = jnp.concatenate([x[1:], jnp.zeros_like(x[:1])])

    def step(near_above, rows):
        row, row_below = rows
        out = _cols_up(row) | _cols_down(row) | near_above | near_cols(row_below)
        return near_cols(row), out

    _, out = jax.lax.scan(step, jnp.zeros_like(x[0]), (x, below))
    return out
