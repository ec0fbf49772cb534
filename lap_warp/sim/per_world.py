"""Model fields with one value per world, for domain randomisation.

MuJoCo Warp reads world ``w``'s value of a model field at ``w % shape[0]``:
a field put on the device with a leading dimension of 1 is shared by every
world, one of N gives each world its own. ``batch_per_world`` gives a field
that dimension after ``put_model`` by replacing its array with N copies; it
must happen before any pass is captured, since a captured graph keeps the
arrays it was captured with.
"""

from __future__ import annotations

import numpy as np
import warp as wp

# The inertial fields ``mjw.set_const`` propagates, and the constants it derives from them
# (which must then be per world too, or every world would get world 0's): the subtree
# masses (subtree_com, the base's weight), the inverse weights in qpos0 (the constraint
# solver's regularisation) and the actuators' acceleration from a unit force.
INERTIAL_FIELDS = ("body_mass", "body_ipos", "body_inertia", "body_iquat")
DERIVED_CONSTANTS = ("body_subtreemass", "body_invweight0", "dof_invweight0", "tendon_invweight0", "actuator_acc0")


def batch_per_world(model, name: str, num_worlds: int) -> wp.array:
    """Give model field ``name`` a leading world dimension of ``num_worlds`` (in place; a field that
    has one already, or holds nothing, is left as it is); returns its array."""
    array = getattr(model, name)
    if array.shape[0] == num_worlds or array.size == 0:
        return array
    if array.shape[0] != 1:
        raise ValueError(f"model field {name} has {array.shape[0]} worlds, not 1 or {num_worlds}")
    values = array.numpy()
    copies = np.ascontiguousarray(np.broadcast_to(values, (num_worlds,) + values.shape[1:]))
    batched = wp.array(copies, dtype=array.dtype, device=array.device)
    batched._is_batched = True  # as put_model marks its batched fields
    setattr(model, name, batched)
    return batched
