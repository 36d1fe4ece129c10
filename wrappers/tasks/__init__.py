"""Task definitions; importing this package registers every task with :mod:`wrappers.registry`."""

from wrappers.tasks import locomotion, reacher  # noqa: F401
