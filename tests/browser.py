"""A headless Chromium for tests, driven over its DevTools protocol (CDP) on a WebSocket.

No Python dependency beyond the venv's `websockets`: the browser is started with
`--remote-debugging-port=0`, writes the port it took to `DevToolsActivePort` in its
profile folder, lists its page at http://127.0.0.1:PORT/json/list, and each CDP command
is one JSON message on the page's WebSocket (https://chromedevtools.github.io/
devtools-protocol/). Clicks and keys go through `Input.dispatch*Event`, as a user's do
(the element must be visible and on top at its centre), not through `element.click()`.

`find_chromium()` gives the executable, installing Debian's `chromium` package with
apt-get when it is missing and this process may (system_packages.installed), or None
with the reason why not. Every wait has a deadline.
"""

import base64
import contextlib
import itertools
import json
import os
import signal
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

from ros_testing import STARTUP_TIMEOUT_S
from system_packages import installed
from websockets.sync.client import connect

CANDIDATES = ('chromium', 'chromium-browser', 'google-chrome', 'google-chrome-stable')
CALL_TIMEOUT_S = 30.0
PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


class BrowserError(RuntimeError):
    """The browser did not start, or a DevTools command failed."""


def find_chromium() -> tuple[str | None, str]:
    """(the Chromium executable, '') or (None, why there is none)."""
    return installed('chromium', *CANDIDATES)


class Browser:
    """One headless Chromium with one page; `with Browser(path) as b:` closes it."""

    def __init__(self, executable: str, width: int = 1280, height: int = 800):
        self._profile = tempfile.TemporaryDirectory(prefix='eyerobot-chromium-',
                                                    ignore_cleanup_errors=True)
        self._log = open(Path(self._profile.name) / 'chromium.log', 'w+',  # noqa: SIM115
                         encoding='utf-8', errors='replace')
        args = [executable, '--headless=new', '--remote-debugging-port=0',
                f'--user-data-dir={self._profile.name}', f'--window-size={width},{height}',
                '--no-first-run', '--no-default-browser-check', '--disable-extensions',
                '--disable-background-networking', '--disable-component-update',
                '--disable-sync', '--disable-default-apps', '--disable-dev-shm-usage',
                '--disable-gpu', '--mute-audio', '--hide-scrollbars', 'about:blank']
        if os.geteuid() == 0:
            args.insert(1, '--no-sandbox')  # Chromium refuses to run as root with it
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        self.events: list[dict] = []
        self._ids = itertools.count(1)
        self._ws = None
        self._closing = contextlib.ExitStack()
        try:
            self._ws = self._closing.enter_context(
                connect(self._page_socket(), max_size=None, open_timeout=10))
        except BaseException:
            self.close()
            raise

    def _page_socket(self) -> str:
        active = Path(self._profile.name) / 'DevToolsActivePort'
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while True:
            if self.proc.poll() is not None:
                raise BrowserError(f'chromium exited with {self.proc.returncode}:\n'
                                   f'{self.output()[-2000:]}')
            if active.is_file() and active.read_text().strip():
                port = int(active.read_text().split()[0])
                try:
                    with urllib.request.urlopen(f'http://127.0.0.1:{port}/json/list',
                                                timeout=5) as answer:
                        pages = [t for t in json.load(answer) if t.get('type') == 'page']
                    if pages:
                        return pages[0]['webSocketDebuggerUrl']
                except OSError:
                    pass
            if time.monotonic() > deadline:
                raise BrowserError(f'chromium opened no DevTools page within '
                                   f'{STARTUP_TIMEOUT_S} s:\n{self.output()[-2000:]}')
            time.sleep(0.1)

    def output(self) -> str:
        self._log.flush()
        self._log.seek(0)
        return self._log.read()

    # ---- DevTools --------------------------------------------------------------------

    def call(self, method: str, timeout_s: float = CALL_TIMEOUT_S, **params) -> dict:
        """One CDP command and its result; events that come meanwhile go to `events`."""
        id_ = next(self._ids)
        self._ws.send(json.dumps({'id': id_, 'method': method, 'params': params}))
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError(f'{method}: no answer within {timeout_s} s')
            try:
                message = json.loads(self._ws.recv(timeout=left))
            except TimeoutError:
                continue
            if message.get('id') == id_:
                if 'error' in message:
                    raise BrowserError(f'{method}: {message["error"]}')
                return message.get('result', {})
            if 'method' in message:
                self.events.append(message)

    def evaluate(self, expression: str):
        """The value of a JavaScript expression in the page (awaited if a promise)."""
        result = self.call('Runtime.evaluate', expression=expression, returnByValue=True,
                           awaitPromise=True)
        if 'exceptionDetails' in result:
            details = result['exceptionDetails']
            text = details.get('exception', {}).get('description') or details.get('text')
            raise BrowserError(f'{expression!r} threw: {text}')
        return result.get('result', {}).get('value')

    def wait_for(self, expression: str, timeout_s: float, what: str, poll_s: float = 0.1,
                 idle=time.sleep):
        """The first truthy value of `expression`; fails with `what` (and what the page
        shows) after `timeout_s`. `idle(poll_s)` runs between tries (a sleep, or a ROS
        node's spin)."""
        deadline = time.monotonic() + timeout_s
        while True:
            value = self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                shows = self.evaluate('document.body ? document.body.innerText : ""') or ''
                raise AssertionError(f'timed out after {timeout_s} s waiting for {what}; '
                                     f'the expression {expression!r} gives {value!r}; the '
                                     f'page shows: {shows[:3000]}')
            idle(poll_s)

    def open(self, url: str, timeout_s: float = 30.0) -> None:
        """Load `url` and wait until the document and its scripts have loaded."""
        self.call('Page.navigate', url=url)
        self.wait_for('document.readyState === "complete" && location.href', timeout_s,
                      f'{url} to load')

    def viewport(self, width: int, height: int, scale: float = 1.0,
                 mobile: bool = False) -> None:
        """The window as a desktop's or a phone's (`mobile`: touch, the meta viewport)."""
        self.call('Emulation.setDeviceMetricsOverride', width=width, height=height,
                  deviceScaleFactor=scale, mobile=mobile)
        self.call('Emulation.setTouchEmulationEnabled', enabled=mobile)

    def centre(self, selector: str) -> tuple[float, float]:
        """The centre of the element in the viewport, scrolled into view; it must be the
        element (or inside it) that a click there reaches."""
        found = self.evaluate(f"""(() => {{
            const e = document.querySelector({json.dumps(selector)});
            if (!e) return 'missing';
            e.scrollIntoView({{block: 'center', inline: 'center'}});
            const r = e.getBoundingClientRect();
            if (r.width === 0 || r.height === 0) return 'invisible';
            const x = r.left + r.width / 2, y = r.top + r.height / 2;
            const top = document.elementFromPoint(x, y);
            if (!top || !(top === e || e.contains(top))) return 'covered';
            return [x, y];
        }})()""")
        if not isinstance(found, list):
            raise AssertionError(f'{selector}: {found}, cannot be clicked')
        return found[0], found[1]

    def click(self, selector: str) -> None:
        x, y = self.centre(selector)
        for kind in ('mouseMoved', 'mousePressed', 'mouseReleased'):
            self.call('Input.dispatchMouseEvent', type=kind, x=x, y=y, button='left',
                      clickCount=0 if kind == 'mouseMoved' else 1)

    def key(self, key: str) -> None:
        """Press and release one printable key, as typed (keydown with its text)."""
        code = f'Key{key.upper()}' if key.isalpha() else f'Digit{key}'
        self.call('Input.dispatchKeyEvent', type='keyDown', key=key, text=key, code=code,
                  unmodifiedText=key)
        self.call('Input.dispatchKeyEvent', type='keyUp', key=key, code=code)

    def set_file(self, selector: str, path: Path) -> None:
        """Choose `path` in the file input `selector`, as the file dialog does (the page
        gets its change event)."""
        found = self.call('Runtime.evaluate',
                          expression=f'document.querySelector({json.dumps(selector)})')
        object_id = found.get('result', {}).get('objectId')
        if object_id is None:
            raise AssertionError(f'{selector}: missing')
        self.call('DOM.setFileInputFiles', files=[str(path)], objectId=object_id)

    def screenshot(self, path: Path, full_page: bool = True) -> bytes:
        """A PNG of the page (all of it, or the viewport) written to `path`."""
        params = {'format': 'png'}
        if full_page:
            metrics = self.call('Page.getLayoutMetrics')
            size = metrics.get('cssContentSize') or metrics['contentSize']
            params.update(captureBeyondViewport=True, clip={
                'x': 0, 'y': 0, 'width': size['width'], 'height': size['height'], 'scale': 1})
        data = base64.b64decode(self.call('Page.captureScreenshot', **params)['data'])
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        return data

    def events_of(self, method: str) -> list[dict]:
        """The params of the events `method` so far (the domain must be enabled)."""
        self.call('Runtime.evaluate', expression='0')  # collects those already sent
        return [e.get('params', {}) for e in self.events if e.get('method') == method]

    # ---- the end ---------------------------------------------------------------------

    def close(self) -> None:
        try:
            self._closing.close()  # the WebSocket
        except OSError:
            pass
        self._ws = None
        try:
            os.killpg(self.proc.pid, signal.SIGTERM)  # the browser and its helpers
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        except ProcessLookupError:  # all gone already
            self.proc.wait()
        self._log.close()
        self._profile.cleanup()

    def __enter__(self) -> 'Browser':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR; AssertionError if `data` is not a PNG."""
    assert data[:8] == PNG_SIGNATURE and data[12:16] == b'IHDR', 'not a PNG'
    return int.from_bytes(data[16:20], 'big'), int.from_bytes(data[20:24], 'big')
