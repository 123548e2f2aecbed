"""The documentation site builds strictly (make docs), and strict means what it says: a
broken link or a page left out of the navigation fails the build."""

import argparse
import functools
import html
import http.server
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MKDOCS = Path(sys.executable).parent / 'mkdocs'
BUILD_TIMEOUT_S = 300.0


def _build(config: Path, site: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(MKDOCS), 'build', '--strict', '-f', str(config), '-d', str(site)],
                          capture_output=True, text=True, timeout=BUILD_TIMEOUT_S,
                          env={**os.environ, 'NO_MKDOCS_2_WARNING': '1'})


@pytest.fixture(scope='module')
def site(tmp_path_factory) -> Path:
    """The site as `make docs` builds it (once for the module's tests)."""
    site = tmp_path_factory.mktemp('site') / 'site'
    result = _build(ROOT / 'mkdocs.yml', site)
    assert result.returncode == 0, result.stderr[-3000:]
    return site


@pytest.fixture
def copy(tmp_path) -> Path:
    """The site's sources in a directory of their own (mkdocs.yml, docs/, the hooks, the
    README the home page is), to break."""
    for name in ('mkdocs.yml', 'README.md'):
        shutil.copy(ROOT / name, tmp_path / name)
    shutil.copytree(ROOT / 'docs', tmp_path / 'docs')
    shutil.copytree(ROOT / 'tools' / 'docs', tmp_path / 'tools' / 'docs')
    return tmp_path


def test_the_site_builds_strictly_with_every_page_and_the_readme_as_its_home(site):
    pages = sorted(p.relative_to(ROOT / 'docs') for p in (ROOT / 'docs').rglob('*.md'))
    for page in pages:
        built = site / ('index.html' if page.name == 'index.md' else
                                     page.with_suffix('') / 'index.html')
        assert built.is_file(), page
    home = (site / 'index.html').read_text(encoding='utf-8')
    assert 'Two commands' in home and 'Where to go next' in home  # the README's sections


def test_the_reference_pages_name_everything_the_code_declares(site):
    """Generated as the site is built (tools/docs/hooks.py): every parameter of every node,
    every topic and service of the graph, every tool, every message and service type."""
    from eyerobot_bringup.launch import NODES
    from eyerobot_common import graph

    def page(name: str) -> str:
        return html.unescape((site / 'reference' / name / 'index.html')
                             .read_text(encoding='utf-8'))
    parameters = page('parameters')
    for node, spec in NODES.items():
        assert f'id="{node}"' in parameters, node
        for param in spec.table:
            assert f'<code>{param.name}</code>' in parameters, (node, param.name)
    topics = page('graph')
    for spec in (*graph.TOPICS, *graph.SERVICES):
        assert f'<code>{spec.name}</code>' in topics and spec.type in topics, spec.name
    tools = page('tools')
    for script in sorted(p.name for p in Path(sys.executable).parent.glob('eyerobot-*')):
        assert f'id="{script}"' in tools and f'usage: {script}' in tools, script
    for command in _subcommands():  # each subcommand's --help too, under its own heading
        assert f'<h3 id="{command.replace(" ", "-")}">' in tools, command
        assert f'usage: {command} ' in tools, command
    messages = page('messages')
    for path in (ROOT / 'eyerobot_msgs').glob('*/*.*'):
        if path.suffix in ('.msg', '.srv'):
            assert f'eyerobot_msgs/{path.suffix[1:]}/{path.stem}' in messages, path


def _subcommands() -> list[str]:
    """The tools' subcommands, from their parsers, depth first (`eyerobot-ctl param set`)."""
    from eyerobot_control import ctl
    from eyerobot_planner import shapes_cli
    from eyerobot_recording import cli

    def walk(prefix: str, parser) -> list[str]:
        found = []
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    found += [f'{prefix} {name}', *walk(f'{prefix} {name}', sub)]
        return found
    return [*walk('eyerobot-ctl', ctl.build_parser()), *walk('eyerobot-bag', cli._parser()),
            *walk('eyerobot-shapes', shapes_cli._parser())]


@pytest.mark.parametrize('breakage, words', [
    (lambda d: (d / 'guides' / 'tests.md').write_text('# Tests\n\n[a page](nowhere.md)\n'),
     "the target 'guides/nowhere.md' is not found"),
    (lambda d: (d / 'stray.md').write_text('# A page no one can reach\n'),
     'stray.md'),
])
def test_a_broken_link_or_a_page_left_out_of_the_navigation_fails_the_build(copy, breakage,
                                                                          words):
    breakage(copy / 'docs')
    result = _build(copy / 'mkdocs.yml', copy / 'site')
    assert result.returncode != 0 and words in result.stderr, result.stderr[-3000:]


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:  # not a line per file on the test's output
        pass


@pytest.fixture(scope='module')
def served_site(site):
    """The built site over HTTP on this machine (search fetches its index: no file://)."""
    handler = functools.partial(_QuietHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(('127.0.0.1', 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f'http://127.0.0.1:{server.server_address[1]}'
    finally:
        server.shutdown()
        server.server_close()


def test_the_site_renders_in_a_browser_and_its_search_finds_a_page(served_site, tmp_path):
    from browser import Browser, find_chromium
    chromium, why = find_chromium()
    if chromium is None:
        pytest.skip(f'no Chromium for the browser test: {why}')
    with Browser(chromium, 1280, 800) as browser:
        for domain in ('Page', 'Runtime'):
            browser.call(f'{domain}.enable')
        for path, heading in (('/', 'eyerobot'), ('/guides/control/', 'Control'),
                              ('/reference/parameters/', 'Parameters')):
            browser.open(served_site + path)
            browser.wait_for('document.querySelector("h1") !== null', 30.0, f'{path} drawn')
            assert browser.evaluate('document.querySelector("h1").textContent.trim()') \
                .startswith(heading), path
            # The theme's navigation and styles are there: the page is laid out, not raw.
            assert browser.evaluate('document.querySelectorAll(".md-nav__link").length') > 10
            assert browser.evaluate('getComputedStyle(document.querySelector(".md-header"))'
                                    '.position') == 'sticky', path
        browser.screenshot(tmp_path / 'parameters.png', full_page=False)
        browser.click('input.md-search__input')  # in the header, at a desktop's width
        browser.wait_for('document.activeElement && '
                         'document.activeElement.classList.contains("md-search__input")',
                         10.0, 'the search box focused')
        for key in 'trocar':
            browser.key(key)
        browser.wait_for('document.querySelectorAll(".md-search-result__item").length > 0',
                         30.0, 'search results for "trocar"')
        links = browser.evaluate('[...document.querySelectorAll(".md-search-result__link")]'
                                 '.map(a => a.href)')
        assert any('/guides/' in link for link in links), links
