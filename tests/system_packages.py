"""Debian packages a test needs (a browser, a virtual display), installed when missing.

`installed(package, executable)` gives the executable's path, running `apt-get install`
(and `apt-get update`, if the package lists are stale) first when it is missing and this
process may (root, apt-get present), or None with the reason why not, for the test's skip.
"""

import os
import shutil
import subprocess

INSTALL_TIMEOUT_S = 300.0   # apt-get install chromium: 12 s here, a minute on a slow mirror
UPDATE_TIMEOUT_S = 120.0


def installed(package: str, *executables: str) -> tuple[str | None, str]:
    """(the first of `executables` found, '') or (None, why there is none)."""
    def which() -> str | None:
        return next((path for name in executables if (path := shutil.which(name))), None)

    path = which()
    if path:
        return path, ''
    if shutil.which('apt-get') is None:
        return None, f'{package} is not installed and there is no apt-get to install it'
    if os.geteuid() != 0:
        return None, f'{package} is not installed and only root may apt-get install it ' \
            f'(run: sudo apt-get install {package})'
    env = {**os.environ, 'DEBIAN_FRONTEND': 'noninteractive'}
    install = ['apt-get', 'install', '-y', '--no-install-recommends', package]
    output = ''
    for command in (install, ['apt-get', 'update'], install):  # stale lists: update, retry
        timeout = UPDATE_TIMEOUT_S if command[1] == 'update' else INSTALL_TIMEOUT_S
        try:
            result = subprocess.run(command, capture_output=True, text=True, env=env,
                                    timeout=timeout, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            return None, f'{" ".join(command)} took more than {timeout:.0f} s'
        output = (result.stdout + result.stderr).strip()
        if command[1] == 'install' and result.returncode == 0:
            break
    path = which()
    if path:
        return path, ''
    last = output.splitlines()[-1] if output else 'no output'
    return None, f'{package} is not installed and apt-get could not install it: {last}'
