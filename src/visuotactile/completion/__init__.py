"""Shape completion: every method behind one call, :func:`complete`.

>>> from visuotactile.completion import complete          # doctest: +SKIP
>>> result = complete(depth, touches, method="cnn")         # doctest: +SKIP
>>> result.mesh, result.timings["total"]                    # doctest: +SKIP

The methods of Watkins-Valls, Varley and Allen (ICRA 2019), each a module that registers
itself: ``cnn`` and ``depth-cnn`` (:mod:`.cnn`, the 3D CNN with and without touch),
``partial`` (:mod:`.partial`), ``convex-hull`` (:mod:`.hull`) and ``gpis`` (:mod:`.gpis`).
The CNN's 40^3 probabilities become a mesh in :mod:`.surface`.
"""
from importlib import import_module

from ..errors import InputError
from .base import METHODS, Completion, check_inputs, complete, register

#: the modules whose import registers the methods; a new method adds its module here
METHOD_MODULES = ("partial", "hull", "gpis", "cnn")
#: the modules whose import registers surface extractors beyond those of :mod:`.surface`
SURFACE_MODULES = ("meshrecon",)

for _name in METHOD_MODULES + SURFACE_MODULES:
    import_module(f"{__name__}.{_name}")
del _name

from .completer import Completer  # noqa: E402  (after the methods it serves have registered)



def parse_methods(text: str) -> list:
    """The method names of a ``--methods a,b,c`` option, each checked against :data:`METHODS`.

    Examples
    --------
    >>> parse_methods("cnn, convex-hull")
    ['cnn', 'convex-hull']
    """
    methods = [m.strip() for m in str(text).split(",") if m.strip()]
    if not methods:
        raise InputError("--methods is empty; expected a comma-separated list such as cnn,gpis")
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise InputError(f"unknown method(s) {', '.join(unknown)}; expected some of "
                         f"{', '.join(sorted(METHODS))}")
    return methods


__all__ = ["complete", "Completion", "Completer", "METHODS", "register", "check_inputs",
           "METHOD_MODULES", "parse_methods"]
