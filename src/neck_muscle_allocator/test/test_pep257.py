# Copyright 2026 Neck project maintainers. Licensed under the Apache License 2.0.
"""Check docstrings with ament_pep257."""

import pathlib

from ament_pep257.main import main
import pytest

PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    """The package's docstrings follow PEP 257 as ament checks it."""
    rc = main(argv=[str(PACKAGE_DIR), str(PACKAGE_DIR / 'test')])
    assert rc == 0, 'Found code style errors / warnings'
