"""rigidpts: graph-theoretic rigidity analysis of jammed disk packings.

The pipeline runs one way: a :class:`~rigidpts.packing.Packing` gives a
:class:`~rigidpts.network.ContactNetwork`; a square boundary of size R gives the
force-balance system ``A(R) f = b(R)``; its rank gives the true nullity ``dn(R)`` and the
length scale ``R0``.
"""

from rigidpts.network import ContactNetwork
from rigidpts.packing.model import Packing

__version__ = "0.1.0"

__all__ = ["Packing", "ContactNetwork", "__version__"]
