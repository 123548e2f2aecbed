"""Debian packages a test needs (a browser, a virtual display), installed when missing.

`installed(package, executable)` gives the executable's path, running `apt-get install`
(and `apt-get update`, if the package lists are stale) first when it is missing and this
process may (root, apt-get present), or None with the reason why not, for the test's skip.
An apt-get or dpkg already at work (another suite installing the same package) is waited for.
"""

import os
import shutil
import subprocess

INSTALL_TIMEOUT_S = 300.0   # apt-get install chromium: 12 s here, a minute on a slow mirror
UPDATE_TIMEOUT_S = 120.0
LOCK_REFUSAL = 'E: Could not get lock'  # apt-get's words when another holds its lock
LOCK_WAIT_S = 240.0         # another apt-get or dpkg (a second clone's suite installing the
                            # same browser) is waited for this long; then its lock is the reason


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
    wait = ['-o', f'DPkg::Lock::Timeout={LOCK_WAIT_S:.0f}']  # another apt-get or dpkg at work
    install = ['apt-get', 'install', '-y', '--no-install-recommends', *wait, package]
    update = ['apt-get', 'update', *wait]
    for command in (install, update, install):  # stale lists: update, then try again
        timeout = LOCK_WAIT_S + (UPDATE_TIMEOUT_S if command is update else INSTALL_TIMEOUT_S)
        try:
            result = subprocess.run(command, capture_output=True, text=True, env=env,
                                    timeout=timeout, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            return None, f'{" ".join(command)} took more than {timeout:.0f} s'
        output = (result.stdout + result.stderr).strip()
        if command is install and (result.returncode == 0 or LOCK_REFUSAL in output):
            break  # installed, or the lock was not given up within LOCK_WAIT_S
    path = which()
    if path:
        return path, ''
    if result.returncode == 0:
        return None, f'apt-get installed {package}, but none of {", ".join(executables)} ' \
            'is on PATH'
    last = output.splitlines()[-1] if output else 'no output'
    return None, f'{package} is not installed and apt-get could not install it: {last}'
