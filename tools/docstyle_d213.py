"""
Move the summary of multi-line docstrings to the second line (pydocstyle D213, as ament).

Usage: python tools/docstyle_d213.py FILE...
"""

import re
import sys

OPENING = re.compile(r'^(?P<indent>[ \t]*)(?P<prefix>[rb]?)"""(?P<text>\S.*)$')


def convert(source):
    """Return `source` with every multi-line docstring's summary on its second line."""
    lines = source.split('\n')
    out = []
    for line in lines:
        match = OPENING.match(line)
        if match and '"""' not in match.group('text'):
            indent = match.group('indent')
            out.append(f'{indent}{match.group("prefix")}"""')
            out.append(f'{indent}{match.group("text")}')
        else:
            out.append(line)
    return '\n'.join(out)


if __name__ == '__main__':
    for name in sys.argv[1:]:
        with open(name) as handle:
            text = handle.read()
        new = convert(text)
        if new != text:
            with open(name, 'w') as handle:
                handle.write(new)
            print('converted', name)
