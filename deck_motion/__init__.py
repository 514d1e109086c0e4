"""Prescribed deck motion of the crane vessel (Table 1 of the paper).

The pure model lives in `deck_motion.motion`; its FMU slave is
`deck_motion/slave.py` (built by `bopcrane_fmu.build`), which is not imported
here so that this package needs no FMI library.
"""

from .motion import (
    CONDITIONS,
    DECK_SIGNAL_NAMES,
    HEADINGS,
    POSE_NAMES,
    TABLE1,
    DeckMotion,
    DeckMotionError,
)

__all__ = [
    "DeckMotion",
    "DeckMotionError",
    "DECK_SIGNAL_NAMES",
    "POSE_NAMES",
    "CONDITIONS",
    "HEADINGS",
    "TABLE1",
]
