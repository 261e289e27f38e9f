"""The vehicle provider's plausible mistakes (stage 07): heights and the track confused.

Each is a substitution of the vehicle's parameters everywhere in its equations and outputs, so
the wrong model is the vehicle itself with one length in the wrong place:

* ``roll_arm_h_r`` -- the height of the roll centre ``h_r`` taken for the roll arm ``h_g``;
* ``roll_arm_from_unsprung`` -- the roll arm measured from the unsprung mass's centre,
  ``h_r + h_g`` instead of ``h_g``;
* ``load_transfer_half_track`` -- half the track ``t_w / 2`` where the track belongs (the
  left/right load transfer twice as large).

Only the models whose topology declares ``"vehicle"`` get them: the family's ``register()``
adds this provider to :data:`course_lib.models.mutations.PROVIDERS`.
"""
from __future__ import annotations

from ...models.mutations.base import Mutation

__all__ = ["vehicle_mutations", "FAMILIES"]

FAMILIES = ("roll_arm_h_r", "roll_arm_from_unsprung", "load_transfer_half_track")


def vehicle_mutations(model) -> list:
    """The mistakes above for a model with the parameters ``h_g``, ``h_r`` and ``t_w``.

    Examples
    --------
    >>> from course_lib.models import vehicle, double_pendulum
    >>> [m.key for m in vehicle_mutations(vehicle())]
    ['roll_arm_h_r', 'roll_arm_from_unsprung', 'load_transfer_half_track']
    >>> vehicle_mutations(double_pendulum())
    []
    """
    sym = {p.name: p.symbol for p in model.parameters}
    if not {"h_g", "h_r", "t_w"} <= set(sym):
        return []
    h_g, h_r, t_w = sym["h_g"], sym["h_r"], sym["t_w"]
    arm = ("The body rolls about the roll axis through the roll centre R, so what its inertia "
           "force and its weight act with is the height of its centre of mass above that axis, "
           f"the roll arm {h_g}")
    return [
        Mutation("roll_arm_h_r", f"the height of the roll centre {h_r} is taken for the roll "
                 f"arm {h_g}", arm + f"; {h_r} is where the axis is.", "vehicle",
                 subs={h_g: h_r}),
        Mutation("roll_arm_from_unsprung", f"the roll arm is measured from the unsprung mass's "
                 f"centre ({h_r} + {h_g} instead of {h_g})", arm + ", measured from R, not from "
                 "the unsprung mass's centre of mass.", "vehicle", subs={h_g: h_r + h_g}),
        Mutation("load_transfer_half_track", f"the loads are transferred over half the track "
                 f"({t_w}/2 where the track {t_w} belongs)", f"The wheels of an axle stand "
                 f"{t_w}/2 to either side of the centreline, {t_w} apart: a roll moment moves "
                 f"the load (moment)/{t_w} from the inner wheel to the outer one.", "vehicle",
                 subs={t_w: t_w / 2}),
    ]
