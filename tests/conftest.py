"""Shared by every test directory: pytest puts the directory of this file on ``sys.path`` (its
rule for a ``conftest.py`` outside a package), so the references in ``tests/scale_reference.py``
import as ``scale_reference`` from any test module."""
