"""The paper valve's Perondi-Guenther map, stored (:meth:`servopneu.plant.valve.PerondiGuenther.paper`).

It is ``PerondiGuenther.from_iso6358(ISO6358Valve.paper(), order=5, anchor_pressure=6e5)``: least-squares
branches P of degree 5 [kg/s] matching the ISO 6358 valve of the paper's 420 L/min at full opening, held
to the nominal flow at 6 bar absolute. Computed at import, that fit moved in its last bits with the BLAS
kernel (``OPENBLAS_CORETYPE``) and numpy's SIMD level (AVX-512 or AVX2), and with it the paper rig's
truth and every log simulated with it; stored (as computed on main at 0d004ed), it is the same on every
machine. tests/plant/test_valve.py checks that it is still that fit.
"""

from __future__ import annotations

from typing import Any

_CHARGING = (0.013509344035484405, 0.032210471245595215, -0.17498655468474045, 0.7391282464520882,
             -1.173016482867829, 0.6707477037471232)
_DISCHARGING = (0.04360390424110891, -0.19812619936653642, 0.6036501272887449, -0.9477782263790134,
                0.7356146378318198, -0.2231815064620765)
#: the four branches in ``PATHS`` order (supply to 1, 1 to exhaust, supply to 2, 2 to exhaust) [kg/s]
PAPER_BRANCHES = (_CHARGING, _DISCHARGING, _CHARGING, _DISCHARGING)


def paper_fit() -> dict[str, Any]:
    """The fit record of the stored map (a new dict on each call).

    Returns
    -------
    dict : method, anchor pressure [Pa], RMS deviation from the ISO valve per chamber and sign of u as a
        fraction of the choked flow [-]
    """
    return {"method": "least squares to an ISO 6358 valve at full opening, P of degree 5",
            "anchor_pressure": 600000.0,
            "rms_deviation_fraction_of_choked_flow": {
                "chamber_1_positive_u": 0.01904603068145574, "chamber_1_negative_u": 0.006377502199709771,
                "chamber_2_positive_u": 0.006377502199709771, "chamber_2_negative_u": 0.01904603068145574}}
