"""The version of fnnsmc-cg, its one source (pyproject.toml reads it; ``fnnsmc_cg.__version__`` and
the bundles' banners (:func:`codegen.bundle.toolkit_version`) re-export it).  It lives in the bottom
layer so that ``codegen``, which may not import ``fnnsmc_cg``, reads the same string."""

__all__ = ["__version__"]

__version__ = "0.1.0"
