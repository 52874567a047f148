"""Twin of the sensing shoe (``can_shoe_load``): ``measure() -> (4,)``, the load-cell forces
in N (order heel_lateral, heel_medial, forefoot, toe; compression positive), from the world
quantity ``shoe_load`` keyed by ``side`` (``left``/``right``).

The front end of each cell: a zero-load reading (``zero_load``, the insole's preload and
the bridge imbalance, plus a random turn-on part ``zero_load_std``), white noise, the
measuring range of the DBC signal (an input beyond it reads the range limit and sets
``Overload``) and the DBC's 0.5 N quantisation.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from exokit_models.dbc import si_factor
from exokit_models.dbc_params import SHOE_CELLS, ShoeLoadParams
from exokit_sim.twin_dbc import SENSOR_FAULTS, DbcTwin, DbcTwinParams

__all__ = ["ShoeLoadTwin", "ShoeLoadTwinParams"]

_N = len(SHOE_CELLS)


class ShoeLoadTwinParams(DbcTwinParams):
    noise: float = Field(0.3, ge=0, description="white noise std per cell, N")
    zero_load: list[float] = Field(
        default_factory=lambda: [0.0] * _N,
        min_length=_N,
        max_length=_N,
        description="N each cell reads unloaded (preload, bridge imbalance)",
    )
    zero_load_std: float = Field(0.0, ge=0, description="std of a random turn-on zero, N")


class ShoeLoadTwin(DbcTwin):
    """Four load cells of one shoe. ``noise_burst`` kw: ``amplitude`` (N std per cell,
    default four times the range: interference driving the amplifiers to their rails, so
    ``Overload`` is set and the driver's range and max_step checks trip)."""

    driver = "can_shoe_load"
    driver_params = ShoeLoadParams
    Params = ShoeLoadTwinParams
    fault_kinds = SENSOR_FAULTS

    def setup(self) -> None:
        self.cells = []
        #: per cell: frame name, signal, factor and ``TxFrame.raw_plan`` (inlined raw codes)
        self._codes: list[tuple] = []
        order: list[str] = []
        lo, hi = np.zeros(_N), np.zeros(_N)
        for i, ref in enumerate(self.dp.signals):
            msg, sig = self.resolve(ref)
            k = si_factor(sig.unit, where=sig.name, override=self.dp.si_scale.get(sig.name))
            tx = self.frame(msg.name)
            self.cells.append((tx, sig.name, k))
            self._codes.append((tx.name, sig.name, k, *tx.raw_plan(sig.name)))
            lo[i], hi[i] = sorted((k * (sig.minimum or 0.0), k * (sig.maximum or 0.0)))
            if msg.name not in order:
                order.append(msg.name)
        self.order = [self.frame(n) for n in order]
        self.lo, self.hi = lo, hi
        self._lo, self._hi = lo.tolist(), hi.tolist()
        self.rated = float(np.max(np.maximum(np.abs(lo), np.abs(hi))))
        self.overload = {
            tx.name: "Overload" for tx in self.order if "Overload" in tx.message.signal_tree
        }
        p = self.params
        self.zero = np.asarray(p.zero_load, dtype=float) + self.rng.normal(0.0, p.zero_load_std, _N)
        self._require_nan_codes([(tx, s) for tx, s, _ in self.cells])

    def sample(self, now: float):
        f = np.asarray(self.measure(), dtype=float).reshape(_N)
        v = f + self.zero + self.rng.normal(0.0, 1.0, _N) * self.params.noise
        if self._active:
            v = v + self.burst(_N, default=4.0 * self.rated)
        raws: dict[str, dict[str, int]] = {tx.name: self.seq_raw(tx) for tx in self.order}
        sna = self.nan_active()
        for (tx, s, k), (name, _, _, rlo, rhi, off, sc), x, lo, hi in zip(
            self.cells, self._codes, v.tolist(), self._lo, self._hi, strict=True
        ):
            raw = raws[name]
            if not lo <= x <= hi:  # the amplifier saturates at the range
                x = lo if x < lo else hi
                bit = self.overload.get(name)
                if bit:
                    raw[bit] = 1
            if sna:
                raw[s] = self.code(tx, s, x / k)
            else:
                r = round((x / k - off) / sc)  # TxFrame.raw, inlined
                raw[s] = rlo if r < rlo else rhi if r > rhi else int(r)
        return [(tx, raws[tx.name]) for tx in self.order]
