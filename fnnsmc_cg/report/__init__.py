"""The paper's report: the main job (``paper``), the claims it checks (``claims``), and figures (``plots``).

Submodules are imported by name; this package imports none of them.
"""
