"""Compiled kernels of the reader (docs/log-format.md, *How it reads*), plain byte loops
compiled with numba (:func:`vsctl.jit.kernel`); the reader calls them only with the JIT on. Its
pure-Python paths give the same results and are the reference the tests hold them to.

:func:`frame_messages` slices the message records out of a decompressed chunk into arrays.
:func:`tokenize` checks that every JSON message of a channel has the layout of a template (the
first message, its values replaced by a placeholder) and records each value's kind and text.
Numbers that Clinger's fast path converts exactly (a significand of at most 2^53 and a power of
ten of at most 22 either way) are converted here, the others copied out as text for one
``orjson.loads``; another layout, an escape or an invalid number stops the kernel, and the
reader's checked path decodes the channel and names the problem.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np
from numpy.typing import NDArray

from vsctl.jit import kernel

F = TypeVar("F", bound=Callable[..., Any])


def _inline(fn: F) -> F:
    """A helper compiled into its callers (numba inlines it at the IR level: no call, no
    reference counting of the arrays passed); the function itself when the JIT is off."""
    return cast(F, numba.njit(inline="always", cache=True)(fn))

MESSAGE_OPCODE = 0x05
MIN_MESSAGE_RECORD = 9 + 22  # opcode, length, then channel, sequence, log and publish time

# value kinds recorded by tokenize
K_INT, K_FLOAT, K_NULL, K_TRUE, K_FALSE, K_STR = 0, 1, 2, 3, 4, 5
PLACEHOLDER = 1  # the byte that stands for a value in a skeleton

# framing status
OK, HEADER_CUT, PAST_END, SHORT_MESSAGE, OTHER_RECORD = 0, 1, 2, 3, 4
# tokenize status
T_OK, T_LAYOUT, T_SYNTAX = 0, 1, 2

_POW10 = np.array([10.0**k for k in range(23)], dtype=np.float64)  # exact doubles
# Array indexes in the tokenizer are cast to unsigned (``a[_U(i)]``, the same bits: every index
# there is ≥ 0): compiled, a signed index costs a wrap-around check at each access.
_U = np.uint64
_MAX_EXACT = 2**53


@_inline
def _uint(data: NDArray[np.uint8], at: int, width: int) -> int:
    """Little-endian unsigned integer of ``width`` bytes (≤ 8; a top byte ≥ 0x80 in 8 bytes
    wraps negative, which the callers treat as out of range)."""
    v = 0
    for k in range(width):
        v |= int(data[at + k]) << (8 * k)
    return v


@kernel
def frame_messages(data: NDArray[np.uint8], chan: NDArray[np.int64], seq: NDArray[np.int64],
                   log_t: NDArray[np.int64], pub_t: NDArray[np.int64],
                   start: NDArray[np.int64], end: NDArray[np.int64]) -> tuple[int, int, int]:
    """Walk the records of a decompressed chunk; fill the arrays (capacity ≥ len(data) // 31
    + 1) for each message record. Returns (status, messages, byte position of the record that
    stopped the walk)."""
    size = data.shape[0]
    pos = 0
    n = 0
    while pos < size:
        if pos + 9 > size:
            return HEADER_CUT, n, pos
        op = int(data[pos])
        length = _uint(data, pos + 1, 8)
        body = pos + 9
        if length < 0 or length > size - body:
            return PAST_END, n, pos
        if op != MESSAGE_OPCODE:
            return OTHER_RECORD, n, pos
        if length < 22:
            return SHORT_MESSAGE, n, pos
        chan[n] = _uint(data, body, 2)
        seq[n] = _uint(data, body + 2, 4)
        log_t[n] = _uint(data, body + 6, 8)
        pub_t[n] = _uint(data, body + 14, 8)
        start[n] = body + 22
        end[n] = body + length
        n += 1
        pos = body + length
    return OK, n, pos


@_inline
def _is_digit(b: int) -> bool:
    return 48 <= b <= 57


@_inline
def _number(buf: NDArray[np.uint8], i: int, e: int) -> tuple[int, int, int, int, int]:
    """A JSON number at buf[i]: (end, kind, significand or -1 if beyond 2^53 / 19 digits,
    power of ten, sign). end = -1 for invalid JSON."""
    sign = 1
    if i < e and buf[_U(i)] == 45:  # '-'
        sign = -1
        i += 1
    if i >= e or not _is_digit(buf[_U(i)]):
        return -1, 0, 0, 0, 0
    w = 0
    digits = 0
    exp10 = 0
    kind = K_INT
    if buf[_U(i)] == 48:  # '0' may not be followed by digits
        i += 1
        if i < e and _is_digit(buf[_U(i)]):
            return -1, 0, 0, 0, 0
    else:
        while i < e and _is_digit(buf[_U(i)]):
            if digits < 19:
                w = w * 10 + int(buf[_U(i)]) - 48
                if w > 0:
                    digits += 1
            else:
                exp10 += 1
                if buf[_U(i)] != 48:
                    digits = 99  # significant digits beyond 19: not exact here
            i += 1
    if i < e and buf[_U(i)] == 46:  # '.'
        kind = K_FLOAT
        i += 1
        if i >= e or not _is_digit(buf[_U(i)]):
            return -1, 0, 0, 0, 0
        while i < e and _is_digit(buf[_U(i)]):
            if digits < 19:
                w = w * 10 + int(buf[_U(i)]) - 48
                exp10 -= 1
                if w > 0:
                    digits += 1
            elif buf[_U(i)] != 48:
                digits = 99
            i += 1
    if i < e and (buf[_U(i)] == 101 or buf[_U(i)] == 69):  # 'e' 'E'
        kind = K_FLOAT
        i += 1
        esign = 1
        if i < e and (buf[_U(i)] == 43 or buf[_U(i)] == 45):
            if buf[_U(i)] == 45:
                esign = -1
            i += 1
        if i >= e or not _is_digit(buf[_U(i)]):
            return -1, 0, 0, 0, 0
        ev = 0
        while i < e and _is_digit(buf[_U(i)]):
            if ev < 100000:
                ev = ev * 10 + int(buf[_U(i)]) - 48
            i += 1
        exp10 += esign * ev
    if digits > 19 or w > _MAX_EXACT:
        w = -1
    return i, kind, w, exp10, sign


@_inline
def _literal(buf: NDArray[np.uint8], i: int, e: int, word: NDArray[np.uint8]) -> bool:
    n = word.shape[0]
    if i + n > e:
        return False
    for k in range(n):  # noqa: SIM110 - a loop numba compiles
        if buf[_U(i + k)] != word[_U(k)]:
            return False
    return True


_NULL = np.frombuffer(b"null", dtype=np.uint8)
_TRUE = np.frombuffer(b"true", dtype=np.uint8)
_FALSE = np.frombuffer(b"false", dtype=np.uint8)


@kernel
def tokenize(buf: NDArray[np.uint8], starts: NDArray[np.int64], ends: NDArray[np.int64],
             skel: NDArray[np.uint8], skel_len: int, nvals: int, kinds: NDArray[np.int8],
             values: NDArray[np.float64], text: NDArray[np.uint8], slots: NDArray[np.int64],
             str_start: NDArray[np.int64], str_end: NDArray[np.int64],
             template: bool) -> tuple[int, int, int, int, int]:
    """Tokenize messages buf[starts[i]:ends[i]]. With ``template``, message 0 only: write its
    skeleton into ``skel`` and return its length and value count. Otherwise check every
    message against ``skel`` and fill ``kinds``/``values`` (n × nvals, flat), the text of the
    numbers not converted here (comma-separated) and their flat slots. Returns (status,
    message index where it stopped, skeleton length or text length, values per message or
    slot count, 0)."""
    n = 1 if template else starts.shape[0]
    nulls, trues, falses = _NULL, _TRUE, _FALSE
    tpos = 0
    nslots = 0
    sk = 0
    v = 0
    for m in range(n):
        i = starts[_U(m)]
        e = ends[_U(m)]
        sk = 0
        v = 0
        base = m * nvals
        while i < e:
            b = int(buf[_U(i)])
            value_kind = -1
            if b == 34:  # '"': a key (followed by ':') or a string value
                j = i + 1
                while j < e and buf[_U(j)] != 34:
                    if buf[_U(j)] == 92 or buf[_U(j)] < 32:  # an escape or a control byte
                        return T_SYNTAX, m, 0, 0, 0
                    j += 1
                if j >= e:
                    return T_SYNTAX, m, 0, 0, 0
                if j + 1 < e and buf[_U(j + 1)] == 58:  # ':' — a key: part of the skeleton
                    for k in range(i, j + 1):
                        if template:
                            skel[_U(sk)] = buf[_U(k)]
                        elif sk >= skel_len or skel[_U(sk)] != buf[_U(k)]:
                            return T_LAYOUT, m, 0, 0, 0
                        sk += 1
                    i = j + 1
                    continue
                value_kind = K_STR
                if not template:
                    str_start[_U(base + v)] = i + 1
                    str_end[_U(base + v)] = j
                    values[_U(base + v)] = 0.0
                i = j + 1
            elif b == 45 or _is_digit(b):
                end, kind, w, exp10, sign = _number(buf, i, e)
                if end < 0:
                    return T_SYNTAX, m, 0, 0, 0
                value_kind = kind
                if not template:
                    if w >= 0 and kind == K_INT and exp10 == 0:
                        values[_U(base + v)] = float(sign * w)  # "-0" is the integer 0
                    elif w >= 0 and -22 <= exp10 <= 22:
                        x = float(w)
                        x = x * _POW10[_U(exp10)] if exp10 >= 0 else x / _POW10[_U(-exp10)]
                        values[_U(base + v)] = sign * x
                    else:  # left to orjson: copied out as text
                        for k in range(i, end):
                            text[_U(tpos)] = buf[_U(k)]
                            tpos += 1
                        text[_U(tpos)] = 44  # ','
                        tpos += 1
                        slots[_U(nslots)] = base + v
                        nslots += 1
                        values[_U(base + v)] = 0.0
                i = end
            elif b == 110 or b == 116 or b == 102:  # null, true, false
                word = nulls if b == 110 else (trues if b == 116 else falses)
                if not _literal(buf, i, e, word):
                    return T_SYNTAX, m, 0, 0, 0
                value_kind = K_NULL if b == 110 else (K_TRUE if b == 116 else K_FALSE)
                if not template:
                    values[_U(base + v)] = np.nan if b == 110 else (1.0 if b == 116 else 0.0)
                i += word.shape[0]
            else:  # structure: { } [ ] , : and whitespace
                if template:
                    skel[_U(sk)] = b
                elif sk >= skel_len or skel[_U(sk)] != b:
                    return T_LAYOUT, m, 0, 0, 0
                sk += 1
                i += 1
                continue
            # a value: a placeholder in the skeleton
            if template:
                skel[_U(sk)] = PLACEHOLDER
            else:
                if sk >= skel_len or skel[_U(sk)] != PLACEHOLDER or v >= nvals:
                    return T_LAYOUT, m, 0, 0, 0
                kinds[_U(base + v)] = value_kind
            sk += 1
            v += 1
        if not template and (sk != skel_len or v != nvals):
            return T_LAYOUT, m, 0, 0, 0
    if template:
        return T_OK, 0, sk, v, 0
    return T_OK, n, tpos, nslots, 0
