"""Shoulder-muscle parameters of the MoBL-ARMS upper-limb model, as numbers read from its file.

Source [V]: OpenSim model ``MOBL_ARMS_41.osim`` (MoBL-ARMS 4.1, the dynamic upper-limb model
of Saul et al., Comput Methods Biomech Biomed Engin 18:1445, 2015, built on Holzbaur, Murray
& Delp, Ann Biomed Eng 33:829, 2005; credits in the file: K. R. Saul, W. M. Murray, C. M.
Goehler, M. Daly, M. E. Vidt, D. L. Crouch), the copy in repository ``aikkala/user-in-the-box``,
path ``UIB/envs/mobl_arms/models/MOBL_ARMS_41.osim``, commit
``edc205d70577b3b3af832da2af494d71bf03bedc`` (read with the tool library, 2026-12-20).
Each muscle there is a ``Millard2012EquilibriumMuscle``; the four numbers below are its
``max_isometric_force`` (N), ``optimal_fiber_length`` (m), ``tendon_slack_length`` (m) and
``pennation_angle_at_optimal`` (rad), copied digit for digit (the file's own 17-digit
spellings rounded to the digits it was written with, e.g. 1218.9000000000001 -> 1218.9).
Only the numbers are kept here, not the file.

``TRANSCRIBED_2005`` keeps, beside them, the values the shoulder model carried before it was
checked (transcribed from Holzbaur et al. 2005 from memory, tagged [R] then):
``PARAMETER_CHECK`` is the table of both, and ``tests/test_musculoskeletal_shoulder.py``
asserts that the wearer's muscles now carry the file's. The differences are in the forces
(MoBL-ARMS revised Holzbaur's 2005 forces; e.g. teres major 425.4 -> 144 N, latissimus
1059.9 -> 797 N in total, posterior deltoid 259.9 -> 201.6 N) and two small slack lengths;
coracobrachialis' pennation was 0 and is 27 deg in the file.
"""

from __future__ import annotations

__all__ = [
    "LATISSIMUS_PARTS",
    "MOBL_ARMS_MUSCLES",
    "MOBL_ARMS_SOURCE",
    "PARAMETER_CHECK",
    "TRANSCRIBED_2005",
    "lumped_latissimus",
]

#: Where the numbers come from (repository, path, commit) - cite these, as MODELS.md does.
MOBL_ARMS_SOURCE = {
    "repository": "aikkala/user-in-the-box",
    "path": "UIB/envs/mobl_arms/models/MOBL_ARMS_41.osim",
    "commit": "edc205d70577b3b3af832da2af494d71bf03bedc",
    "model": "MoBL-ARMS 4.1 (Saul et al. 2015; Holzbaur et al. 2005)",
}

#: name -> (max isometric force N, optimal fibre length m, tendon slack length m,
#: pennation at optimal fibre length rad), from MOBL_ARMS_41.osim [V].
MOBL_ARMS_MUSCLES: dict[str, tuple[float, float, float, float]] = {
    "DELT1": (1218.9, 0.0976, 0.093, 0.38397244),
    "DELT2": (1103.5, 0.1078, 0.1095, 0.26179939),
    "DELT3": (201.6, 0.1367, 0.038, 0.31415927),
    "SUPSP": (499.2, 0.0682, 0.0395, 0.12217305),
    "PECM1": (444.3, 0.1442, 0.0028, 0.29670597),
    "LAT1": (290.5, 0.254, 0.12, 0.43633231),
    "LAT2": (317.5, 0.2324, 0.1765, 0.33161256),
    "LAT3": (189.0, 0.2789, 0.1403, 0.36651914),
    "TMAJ": (144.0, 0.1624, 0.02, 0.27925268),
    "CORB": (208.2, 0.0932, 0.097, 0.4712389),
}

#: The three latissimus compartments the wearer lumps into one "LAT".
LATISSIMUS_PARTS = ("LAT1", "LAT2", "LAT3")


def lumped_latissimus() -> tuple[float, float, float, float]:
    """LAT1+LAT2+LAT3 as one muscle: the forces summed, fibre length, slack length and
    pennation averaged (the lumping rule the shoulder model states)."""
    parts = [MOBL_ARMS_MUSCLES[n] for n in LATISSIMUS_PARTS]
    n = len(parts)
    return (
        sum(p[0] for p in parts),
        sum(p[1] for p in parts) / n,
        sum(p[2] for p in parts) / n,
        sum(p[3] for p in parts) / n,
    )


_D = 3.141592653589793 / 180.0

#: The values carried before the check (Holzbaur et al. 2005 from memory) [R].
TRANSCRIBED_2005: dict[str, tuple[float, float, float, float]] = {
    "DELT1": (1142.6, 0.0976, 0.0930, 22 * _D),
    "DELT2": (1142.6, 0.1078, 0.1100, 15 * _D),
    "DELT3": (259.9, 0.1367, 0.0380, 18 * _D),
    "SUPSP": (487.8, 0.0682, 0.0400, 7 * _D),
    "PECM1": (364.4, 0.1442, 0.0028, 17 * _D),
    "LAT": (1059.9, 0.2554, 0.1457, 21.7 * _D),
    "TMAJ": (425.4, 0.1624, 0.0200, 16 * _D),
    "CORB": (242.5, 0.0932, 0.0970, 0.0),
}

_FIELDS = ("F0", "l_opt", "l_ts", "pennation")


def _file_row(name: str) -> tuple[float, float, float, float]:
    return lumped_latissimus() if name == "LAT" else MOBL_ARMS_MUSCLES[name]


def _check_rows() -> tuple[tuple[str, str, float, float, bool], ...]:
    rows = []
    for name, old in TRANSCRIBED_2005.items():
        for field, was, now in zip(_FIELDS, old, _file_row(name), strict=True):
            rows.append((name, field, was, now, abs(was - now) <= 5e-4 * max(abs(now), 1e-3)))
    return tuple(rows)


#: (muscle, parameter, transcribed value, MOBL_ARMS_41.osim value, matched within 0.05 %).
PARAMETER_CHECK: tuple[tuple[str, str, float, float, bool], ...] = _check_rows()


if __name__ == "__main__":
    print(f"{'muscle':7} {'param':9} {'transcribed':>12} {'file':>12}  match")
    for name, field, was, now, ok in PARAMETER_CHECK:
        print(f"{name:7} {field:9} {was:12.5g} {now:12.5g}  {'yes' if ok else 'NO'}")
