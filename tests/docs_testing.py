"""The command lines the docs show, and running them as a reader does.

The docs' code blocks (README.md, docs/, bench/README.md) are read for command lines
(`.venv/bin/...`, `make ...`, `export ...`; a line after `$ ` is one too, and the lines
after it up to the next command are the output it shows). A command runs as a shell runs
it, in a directory of its own, with this test run's ROS_DOMAIN_ID and localhost discovery.
"""

import os
import re
import signal
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from graph_testing import with_token
from ros_testing import EXIT_TIMEOUT_S

ROOT = Path(__file__).resolve().parents[1]
PAGES = (ROOT / 'README.md', *sorted((ROOT / 'docs').rglob('*.md')), ROOT / 'bench' / 'README.md')
# How a command line starts: the venv's programs, make, a shell's export and cd.
COMMAND = re.compile(r'(\.venv/bin/\S+|make|export|cd|node)( |$)')
INTERRUPTED = 130  # the exit code of a program ended by Ctrl-C that says so
RUN_TIMEOUT_S = 300.0  # a command run to its end, on a loaded machine
TRACE_TIMEOUT_S = 600.0  # a heart traced on the realistic simulator


@dataclass(frozen=True)
class Shown:
    page: str
    line: int
    command: str             # without its comment; continuation lines joined
    output: tuple[str, ...]  # the lines the docs show after it (after `$ `), if any


def shown_commands() -> list[Shown]:
    """Every command line in the pages' code blocks (indented by 4 or fenced)."""
    found = []
    for page in PAGES:
        lines = page.read_text(encoding='utf-8').splitlines()
        fenced, previous_blank, in_block = False, True, False
        i = 0
        while i < len(lines):
            raw = lines[i]
            if raw.startswith('```'):
                fenced = not fenced
                i += 1
                continue
            in_block = fenced or (raw.startswith('    ') and (in_block or previous_blank))
            previous_blank = not raw.strip()
            text = raw.strip()
            dollar = text.startswith('$ ')
            text = text.removeprefix('$ ')
            if not in_block or not COMMAND.match(text):
                i += 1
                continue
            start = i
            while text.endswith('\\') and i + 1 < len(lines):
                i += 1
                text = text[:-1].rstrip() + ' ' + lines[i].strip()
            command = re.sub(r'\s+#.*$', '', text).strip()
            output = []
            while dollar and i + 1 < len(lines) and lines[i + 1].strip() and \
                    not lines[i + 1].strip().startswith('$ '):
                i += 1
                output.append(lines[i].strip())
            found.append(Shown(str(page.relative_to(ROOT)), start + 1, command, tuple(output)))
            i += 1
    return found


def env() -> dict:
    return with_token({**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})


def run(command: str, cwd: Path, timeout_s: float) -> subprocess.CompletedProcess:
    """A command line run to its end as a shell runs it, in `cwd`."""
    return subprocess.run(['bash', '-c', command], cwd=cwd, env=env(), text=True,
                          capture_output=True, timeout=timeout_s)


class Running:
    """A command run until Ctrl-C, its output collected (by a thread: it may say nothing
    for a while, or a lot)."""

    def __init__(self, command: str, cwd: Path):
        self.process = subprocess.Popen(['bash', '-c', f'exec {command}'], cwd=cwd,
                                        env=env(), text=True, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, start_new_session=True)
        self._lines: list[str] = []
        self._reader = threading.Thread(target=self._collect, daemon=True)
        self._reader.start()

    def _collect(self) -> None:
        for line in self.process.stdout:
            self._lines.append(line)

    @property
    def output(self) -> str:
        return ''.join(self._lines)

    def read(self) -> str:
        return self.output

    def wait_for(self, words: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while words not in self.read():
            assert self.process.poll() is None, f'ended ({self.process.returncode}) before ' \
                f'{words!r}: {self.output[-3000:]}'
            assert time.monotonic() < deadline, f'no {words!r} in {timeout_s:g} s: ' \
                f'{self.output[-3000:]}'
            time.sleep(0.2)

    def interrupt(self) -> int:
        os.killpg(self.process.pid, signal.SIGINT)
        try:
            code = self.process.wait(timeout=EXIT_TIMEOUT_S)
        finally:
            if self.process.poll() is None:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        self._reader.join(timeout=EXIT_TIMEOUT_S)
        return code
