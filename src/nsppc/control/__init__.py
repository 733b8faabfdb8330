"""The controllers: the PPC law and its parts (funnel, task error, null space, observers), the baselines, the protocol.

Importing this package registers PPC and the baselines in the controller registry
(:func:`nsppc.control.protocol.controller_types`); the registry itself imports no controller.
"""

from nsppc.control import baselines, ppc  # noqa: F401  (each registers itself)
