"""Install the `data_files` of ament_python packages that pip installed editable.

An editable install (PEP 660) puts only the Python code on the path; the
`data_files` of setup.py (the ament index marker, package.xml, ...) are not
installed, so `get_package_share_directory` would not find the package. This
script reads each package's setup.py (with `setuptools.setup` captured, so
setup.py stays the one list of those files) and copies them into the prefix.

Usage: python install_data_files.py PREFIX PACKAGE_DIR [PACKAGE_DIR ...]
"""

import runpy
import shutil
import sys
from pathlib import Path
from unittest import mock


def data_files_of(package_dir: Path) -> list[tuple[str, list[str]]]:
    captured = {}
    with mock.patch('setuptools.setup', lambda **kwargs: captured.update(kwargs)):
        runpy.run_path(str(package_dir / 'setup.py'), run_name='__main__')
    return captured.get('data_files', [])


def main(argv: list[str]) -> int:
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    prefix = Path(argv[1])
    for package_dir in map(Path, argv[2:]):
        for destination, sources in data_files_of(package_dir):
            target_dir = prefix / destination
            target_dir.mkdir(parents=True, exist_ok=True)
            for source in sources:
                shutil.copy2(package_dir / source, target_dir / Path(source).name)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
