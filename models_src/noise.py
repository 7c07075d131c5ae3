"""Seeded, deterministic noise for CasADi models: L'Ecuyer's MRG32k3a in exact double arithmetic.

Why this generator: CasADi has no random numbers and no integer operations, so the generator
must be written in doubles and give the same bits in the generated C as in any reference.
MRG32k3a (L'Ecuyer, Oper. Res. 47(1), 1999) was designed for exactly that: its state is six
integers below 2^32, every product in its recurrence is below 2^53 and every reduction is an
exact ``fmod``, so the double version *is* the integer recurrence. Period ~2^191.

Recurrence (state ``s = (s10, s11, s12, s20, s21, s22)``, oldest first, as in RngStreams.c):

    p1 = (1403580 s11 - 810728 s10) mod m1,    m1 = 4294967087
    p2 = ( 527612 s22 - 1370589 s20) mod m2,   m2 = 4294944443
    s <- (s11, s12, p1, s21, s22, p2),
    u  = (p1 - p2) / (m1 + 1)  if p1 > p2 else (p1 - p2 + m1) / (m1 + 1)     in (0, 1).

Seeding (documented, so runs are reproducible and streams provably disjoint): the RngStreams
package of L'Ecuyer, Simard, Chen & Kelton (Oper. Res. 50(6), 2002). From its default package
seed (12345 x 6), stream ``seed`` starts ``seed * 2^127`` steps further on, and within a stream
substream ``k`` starts ``k * 2^76`` steps further on. Every model here uses the stream of its
``seed`` parameter and a fixed substream per *kind* of model (``SUBSTREAM``), so an IMU and a
GNSS with the same seed still draw disjoint, independent sequences, and seeds 0, 1, 2, ... give
non-overlapping streams (2^127 draws apart; no run comes near 2^76). The jump is
``A^(seed 2^127)`` applied by the binary digits of ``seed`` (``SEED_BITS`` precomputed matrices
``A^(2^(127 + j))``, each a 3x3 mat-vec mod m done with the 17-bit split of RngStreams'
``MultModM`` so every product stays below 2^53). It runs in the states' start expressions,
i.e. once, at initialization.

Gaussian numbers: Box-Muller, two uniforms (u1, u2) give ``sqrt(-2 ln u1) cos(2 pi u2)`` and
``... sin(2 pi u2)``; u1 > 0 always (the generator never returns 0).

Usage in a model (see sensor_common.py)::

    rng = Stream(m, seed, "imu")          # six discrete states, start = the seeded stream
    g = rng.normals(6)                    # expressions of the states: the next 6 N(0,1) draws
    rng.advance(m, when=sample)           # the states move on only when ``sample`` is true
"""
from __future__ import annotations

import math

import casadi as ca

M1 = 4294967087
M2 = 4294944443
A12, A13N = 1403580, 810728
A21, A23N = 527612, 1370589
NORM = 1.0 / (M1 + 1)   # 2.328306549295727688e-10, as in L'Ecuyer's code
PACKAGE_SEED = (12345,) * 6
SEED_BITS = 20          # seeds 0 .. 2^20 - 1
STREAM_EXP = 127        # streams are 2^127 steps apart (RngStreams)
SUBSTREAM_EXP = 76      # substreams 2^76 apart (RngStreams)
# A fixed substream per kind of model, so equal seeds of different kinds stay independent.
SUBSTREAM = {"test": 0, "imu": 1, "gnss": 2, "baro": 3, "mag": 4, "odom": 5, "dryden": 6}

# The one-step transition matrices of the two components, acting on (oldest, ..., newest).
A1 = ((0, 1, 0), (0, 0, 1), (M1 - A13N, A12, 0))
A2 = ((0, 1, 0), (0, 0, 1), (M2 - A23N, 0, A21))


# -- integer helpers (build time, Python ints: exact) ------------------------------------------

def _matmul(a, b, m):
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) % m for j in range(3))
                 for i in range(3))


def _matpow2(a, e, m):
    """a^(2^e) mod m by e squarings."""
    for _ in range(e):
        a = _matmul(a, a, m)
    return a


def _matvec_int(a, v, m):
    return tuple(sum(a[i][k] * v[k] for k in range(3)) % m for i in range(3))


def substream_start(kind: str) -> tuple[int, ...]:
    """State of substream ``SUBSTREAM[kind]`` of stream 0 (Python ints)."""
    k = SUBSTREAM[kind]
    s = PACKAGE_SEED
    a1, a2 = _matpow2(A1, SUBSTREAM_EXP, M1), _matpow2(A2, SUBSTREAM_EXP, M2)
    for _ in range(k):
        s = _matvec_int(a1, s[:3], M1) + _matvec_int(a2, s[3:], M2)
    return s


def _jump_matrices():
    """A^(2^(127 + j)) for j < SEED_BITS, both components."""
    a1, a2 = _matpow2(A1, STREAM_EXP, M1), _matpow2(A2, STREAM_EXP, M2)
    out = []
    for _ in range(SEED_BITS):
        out.append((a1, a2))
        a1, a2 = _matmul(a1, a1, M1), _matmul(a2, a2, M2)
    return out


JUMPS = _jump_matrices()


# -- double arithmetic (CasADi expressions or floats) ------------------------------------------

def _mulmod(a: int, s, m: int):
    """(a s) mod m for a constant 0 <= a < 2^32 and 0 <= s < 2^32, every product < 2^53:
    a = a_hi 2^17 + a_lo, (a s) mod m = (((a_hi s) mod m) 2^17 + a_lo s) mod m."""
    a_hi, a_lo = divmod(a, 1 << 17)
    v = ca.fmod(a_hi * s, m) * float(1 << 17) + a_lo * s
    return ca.fmod(v, m)


def _matvec(a, v, m):
    return [ca.fmod(_mulmod(a[i][0], v[0], m) + _mulmod(a[i][1], v[1], m)
                    + _mulmod(a[i][2], v[2], m), m) for i in range(3)]


def seed_is_valid(seed):
    """True (1) when ``seed`` is an integer in 0 .. 2^SEED_BITS - 1."""
    return ca.logic_and(ca.logic_and(seed >= 0, seed < 2.0 ** SEED_BITS), ca.floor(seed) == seed)


def stream_start(seed, kind: str):
    """The six start values (expressions of ``seed``) of stream ``seed``, substream of ``kind``."""
    base = substream_start(kind)
    s1 = [ca.SX(float(x)) for x in base[:3]]
    s2 = [ca.SX(float(x)) for x in base[3:]]
    q = ca.fmax(ca.fmin(ca.floor(seed), 2.0 ** SEED_BITS - 1), 0)
    for j, (a1, a2) in enumerate(JUMPS):
        bit = ca.fmod(ca.floor(q / 2.0 ** j), 2) == 1
        n1, n2 = _matvec(a1, s1, M1), _matvec(a2, s2, M2)
        s1 = [ca.if_else(bit, n, o) for n, o in zip(n1, s1)]
        s2 = [ca.if_else(bit, n, o) for n, o in zip(n2, s2)]
    return s1 + s2


def mrg_step(s):
    """One MRG32k3a step on six values (floats or SX): (new state, uniform in (0, 1))."""
    p1 = ca.fmod(A12 * s[1] - A13N * s[0], M1)
    p1 = ca.if_else(p1 < 0, p1 + M1, p1)
    p2 = ca.fmod(A21 * s[5] - A23N * s[3], M2)
    p2 = ca.if_else(p2 < 0, p2 + M2, p2)
    u = ca.if_else(p1 > p2, (p1 - p2) * NORM, (p1 - p2 + M1) * NORM)
    return [s[1], s[2], p1, s[4], s[5], p2], u


def box_muller(u1, u2):
    """Two independent N(0, 1) numbers from two uniforms in (0, 1)."""
    r = ca.sqrt(-2.0 * ca.log(u1))
    a = 2.0 * math.pi * u2
    return r * ca.cos(a), r * ca.sin(a)


class Stream:
    """An MRG32k3a stream held in six discrete states of a Model.

    ``uniforms(n)`` / ``normals(n)`` return expressions of the *current* states for the next
    draws and remember how far the stream has moved; ``advance(m, when)`` declares the states'
    updates (moved on by all the draws taken, only where ``when`` is true). Take all draws of
    one update before calling ``advance``, once.
    """

    def __init__(self, m, seed, kind: str, prefix: str = "rng"):
        start = stream_start(seed, kind)
        self.names = [f"{prefix}_s{i}" for i in range(6)]
        self.states = [m.state(n, start[i], "1", f"MRG32k3a state {i} (stream 'seed', "
                               f"substream '{kind}')", discrete=True)
                       for i, n in enumerate(self.names)]
        self.current = list(self.states)
        self.draws = 0
        self._advanced = False

    def uniforms(self, n: int):
        out = []
        for _ in range(n):
            self.current, u = mrg_step(self.current)
            out.append(u)
        self.draws += n
        return out

    def normals(self, n: int):
        u = self.uniforms(2 * ((n + 1) // 2))
        out = []
        for i in range(0, len(u), 2):
            out.extend(box_muller(u[i], u[i + 1]))
        return out[:n]

    def advance(self, m, when=1):
        if self._advanced:
            raise ValueError(f"model '{m.name}': Stream.advance called twice")
        self._advanced = True
        for name, old, new in zip(self.names, self.states, self.current):
            m.update(name, ca.if_else(when, new, old))
