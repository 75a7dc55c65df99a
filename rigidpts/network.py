"""The contact network of a packing: contacts as arrays, rattlers, observables, networkx export.

Contacts are pairs ``i < j`` with a minimum-image separation shorter than the contact
distance; rattlers (fewer than ``d + 1`` contacts, removed recursively; 3 for ellipses) keep
their indices but leave the network; forces are the harmonic spring forces of the overlaps.
The definitions and their documentation are in :mod:`rigidpts.packing.contacts`, where the
packing readers use them to check a file's force balance; this module is their public home
and re-exports them unchanged (``rigidpts.network.ContactNetwork`` is that class).
"""

from __future__ import annotations

from rigidpts.packing.contacts import (
    ContactNetwork,
    find_contacts,
    find_rattlers,
    stress_components,
    summarize,
)

__all__ = ["ContactNetwork", "find_contacts", "find_rattlers", "stress_components", "summarize"]
