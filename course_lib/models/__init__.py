"""The models of the course: the model core, and every catalogue builder by its public name.

Every builder returns a :class:`~course_lib.models.base.Model` built on
:mod:`sympy.physics.mechanics`; ``model.eom`` gives its equations of motion. The builders live
with their families and are listed once, in the registry :mod:`course_lib.models.catalogue`;
``import course_lib`` registers the families and binds each public name of the registry here
(``cl.models.four_bar``, ``cl.models.three_rrr``, ...) and in ``__all__``
(:func:`course_lib.models.catalogue.publish`).
"""
from .base import Model, Parameter, UnknownParameterError

# the model core; the registry's public names are added by the face (course_lib/__init__.py)
__all__ = ["Model", "Parameter", "UnknownParameterError"]
