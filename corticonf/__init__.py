"""corticonf: cortical surface analysis by global conformal parametrization.

Implements Lui, Wang & Chan (2005), "Solving PDEs on Manifolds with Global Conformal
Parametrization": surfaces are mapped conformally onto 2D charts, surface PDEs are rewritten
with the conformal factor lambda and solved with regular-grid schemes.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("corticonf")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.1.0"

from corticonf.errors import InputError, SurfaceInputError  # noqa: E402

__all__ = ["InputError", "Surface", "SurfaceInputError", "__version__", "topology"]


def __getattr__(name: str):
    # Surface and topology load SciPy; importing them on first use keeps every command-line
    # stage's start-up (and `corticonf --help`) free of it
    if name in ("Surface", "topology"):
        from corticonf import surface

        return getattr(surface, name)
    raise AttributeError(f"module 'corticonf' has no attribute {name!r}")
