"""Feeding a replay's filters in blocks: a whole recording through a filter in one call.

In an open-loop replay the samples a device writes are known before the session starts:
they are the recording's. A stream filter whose output is a fixed function of its input
sequence (``StreamFilter.replayable``: a ``block_exact`` filter no event changes) can
therefore filter its whole recorded input at once, and a filter reading that filter's
output can follow, down a chain (band-pass -> envelope -> normalisation). Each such filter
then writes, step by step, the next slice of its precomputed output with the timestamps of
what it read (``StreamFilter.replay_output``): every signal holds the same samples at the
same ticks as a replay that filters tick by tick, bit for bit
(tests/test_replay_blocks.py), at the cost of one slice instead of one filter call a step.

Filters fed by anything computed live (a controller's output, a real driver's decoded
frames under ``--frames``) run as they always do.
"""

from __future__ import annotations

import numpy as np

from exokit.component import Component
from exokit.filters import StreamFilter

__all__ = ["precompute_filters"]


def precompute_filters(components: dict[str, Component], known: dict[str, np.ndarray]) -> list[str]:
    """Give every replayable stream filter among ``components`` whose input is in ``known``
    (signal name -> every sample the replay will write to it, in order) its whole output,
    and add that output to ``known``; returns the names of those filters, in the order
    they were computed (a filter after the one it reads)."""
    pending = {n: c for n, c in components.items() if isinstance(c, StreamFilter)}
    done: list[str] = []
    progress = True
    while progress:
        progress = False
        for name, c in list(pending.items()):
            source = c.inputs["in"].spec.name
            if source not in known:
                continue
            del pending[name]
            progress = True
            if not c.replayable():
                continue
            x = known[source]
            fresh = c.build(c.sample_rate)  # as configure builds it: the initial state
            out = fresh.process(x) if len(x) else np.zeros((0, *x.shape[1:]))
            c.replay_output(out)
            known[c.outputs["out"].signal.name] = out
            done.append(name)
    return done
