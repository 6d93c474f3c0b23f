"""
Repair the build-machine paths that the ROS 2 Jazzy PyPI wheels hard-code.

The wheels were built under /opt/python/cp311-cp311 and their exported CMake files (and the
ament resource index) name that prefix: the Python include directory, the numpy include
directory and the parent prefix path. This script rewrites those strings to the paths of the
virtual environment given on the command line. It touches files inside that venv only and is
idempotent (a second run finds nothing left to replace).

Usage: python fix_wheel_paths.py VENV_DIR
"""

import pathlib
import sys
import sysconfig

BUILD_PREFIX = '/opt/python/cp311-cp311'


def replacement_table(venv_dir):
    """Return the (old, new) string pairs, most specific first."""
    import numpy
    python_include = sysconfig.get_paths()['include']
    old_numpy = BUILD_PREFIX + '/lib/python3.11/site-packages/numpy/_core/include'
    return [
        (old_numpy, numpy.get_include()),
        (BUILD_PREFIX + '/include/python3.11', python_include),
        (BUILD_PREFIX, str(venv_dir)),
    ]


def candidate_files(venv_dir):
    """Yield the text files that may hold the build prefix (CMake exports, ament index)."""
    share = venv_dir / 'share'
    for path in share.rglob('*'):
        if path.is_file() and (path.suffix == '.cmake' or 'resource_index' in path.parts):
            yield path
    cmake_lib = venv_dir / 'lib' / 'cmake'
    if cmake_lib.is_dir():
        yield from (p for p in cmake_lib.rglob('*.cmake') if p.is_file())


def main(argv):
    """Rewrite every occurrence of the build prefix; print how many files changed."""
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    venv_dir = pathlib.Path(argv[1]).resolve()
    if not (venv_dir / 'pyvenv.cfg').is_file():
        print(f'fix_wheel_paths: {venv_dir} is not a virtual environment', file=sys.stderr)
        return 2
    table = replacement_table(venv_dir)
    changed = 0
    for path in candidate_files(venv_dir):
        try:
            text = path.read_text(encoding='utf-8')
        except (UnicodeDecodeError, OSError):
            continue
        if BUILD_PREFIX not in text:
            continue
        for old, new in table:
            text = text.replace(old, new)
        path.write_text(text, encoding='utf-8')
        changed += 1
    print(f'fix_wheel_paths: rewrote {changed} files under {venv_dir}')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
