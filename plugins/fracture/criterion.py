"""The interface of a fracture criterion (the fracture plugin's swappable part).

A criterion decides which floes fail from the principal values of their
stress tensors.  Sign convention: **tension positive** (the floe stress of
docs/physics/model.md section 5, paper eq. 9: a floe squeezed by its neighbours has negative principal
stresses), ``sigma1 >= sigma2``, both in Pa, one value per floe.

Write one by subclassing :class:`FractureCriterion` and implementing
:meth:`~FractureCriterion.failed` with array operations (no loop over
floes)::

    import numpy as np
    from floesim.plugins.fracture import FractureCriterion

    class MaxShear(FractureCriterion):
        '''Fails where the maximum shear stress exceeds ``tau`` (Pa).'''

        def __init__(self, tau=1e5):
            self.tau = float(tau)

        def failed(self, state, sigma1, sigma2):
            return 0.5 * (sigma1 - sigma2) > self.tau

and select it with ``fracture.criterion={_target_: mypkg.MaxShear, tau: 2e5}``
(the other keys are passed to the constructor; ``mypkg.py`` in the working
directory is found without ``PYTHONPATH``).  A criterion may also
override :meth:`~FractureCriterion.setup` to keep what it needs from the
simulation (the domain, another plugin's field).

A criterion that reads no stress (one on floe area or thickness alone) sets
``needs_stress = False``: fracture then runs without the stress-history and
collision processes, and passes ``sigma1 = sigma2 = None`` when no stress
field exists.
"""

from __future__ import annotations

import numpy as np


class FractureCriterion:
    """Base class of fracture criteria: which floes fail under their stress."""

    needs_stress: bool = True
    """Whether :meth:`failed` reads ``sigma1, sigma2``.  With ``False`` the fracture process
    does not require the stress field of its ``stress`` setting (stress_history or collision
    may be off); without that field ``failed`` gets ``None`` for both."""

    def setup(self, simulation) -> None:
        """Called once when the fracture plugin is initialized (default: nothing)."""

    def failed(self, state, sigma1: np.ndarray, sigma2: np.ndarray) -> np.ndarray:
        """Boolean array, ``True`` for each floe whose stress lies outside the envelope.

        :param state: the :class:`~floesim.model.state.FloeState` (read ``state.h``,
            ``state.area``, plugin fields ...; do not modify it)
        :param sigma1: larger principal stress (Pa, tension positive), one per floe
            (``None`` for a criterion with ``needs_stress = False`` when no stress field exists)
        :param sigma2: smaller principal stress (Pa), ``sigma2 <= sigma1`` (``None`` as ``sigma1``)
        """
        raise NotImplementedError

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in vars(self).items() if not k.startswith("_"))
        return f"{type(self).__name__}({params})"
