"""Repository-wide pytest set-up: the doctest namespace.

Every doctest under ``rigidpts/`` and ``tests/`` (``--doctest-modules`` in pyproject.toml)
starts with ``np``, ``rigidpts``, ``Packing``, ``ContactNetwork`` and every function of
:mod:`rigidpts.data` (its disk, sphere and ellipse cases alike) already defined, as networkx
and PyRigi do, so examples need no boilerplate imports::

    >>> net = overlapping_network(60, 6, seed=4)
    >>> sweep = rigidpts.sweep_nullity(net, [2, 4, 6], (3.0, 3.0))

The names are those of :func:`doctest_names`. They override a module's own globals of the
same name, which is harmless for ``np``, ``Packing`` and ``ContactNetwork`` (the same
objects); no module of the package outside :mod:`rigidpts.data` binds a name of
``rigidpts.data.__all__`` except by importing it from there
(``tests/test_data.py::test_no_module_of_the_package_shadows_a_data_name``).
"""

from __future__ import annotations

from typing import Any

import pytest


def doctest_names() -> dict[str, Any]:
    """The names injected into every doctest: ``np``, ``rigidpts``, ``Packing``,
    ``ContactNetwork`` and the functions of :mod:`rigidpts.data` (disks, spheres and
    ellipses).

    Imported here, not at the top of the file, so that collecting tests does not depend on
    the package importing cleanly (a broken module then fails the tests that need it).
    """
    import numpy as np

    import rigidpts
    import rigidpts.data
    from rigidpts.network import ContactNetwork
    from rigidpts.packing import Packing

    names: dict[str, Any] = {"np": np, "rigidpts": rigidpts, "Packing": Packing,
                             "ContactNetwork": ContactNetwork}
    names.update({name: getattr(rigidpts.data, name) for name in rigidpts.data.__all__
                  if callable(getattr(rigidpts.data, name))})
    return names


@pytest.fixture(scope="session", autouse=True)
def _rigidpts_doctest_namespace(doctest_namespace: dict[str, Any]) -> None:
    doctest_namespace.update(doctest_names())
