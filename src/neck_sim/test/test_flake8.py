# Copyright 2026 Neck project maintainers. Licensed under the Apache License 2.0.
"""Lint the package with ament_flake8 (ament's configuration: 99 columns, quotes, imports)."""

import pathlib

from ament_flake8.main import main_with_errors
import pytest

PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    """The package has no flake8 errors."""
    rc, errors = main_with_errors(argv=[str(PACKAGE_DIR)])
    assert rc == 0, 'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
