"""The documentation site builds strictly (make docs), and strict means what it says: a
broken link or a page left out of the navigation fails the build."""

import html
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MKDOCS = Path(sys.executable).parent / 'mkdocs'
BUILD_TIMEOUT_S = 300.0


def _build(config: Path, site: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(MKDOCS), 'build', '--strict', '-f', str(config), '-d', str(site)],
                          capture_output=True, text=True, timeout=BUILD_TIMEOUT_S,
                          env={**os.environ, 'NO_MKDOCS_2_WARNING': '1'})


@pytest.fixture
def copy(tmp_path) -> Path:
    """The site's sources in a directory of their own (mkdocs.yml, docs/, the hooks, the
    README the home page is), to break."""
    for name in ('mkdocs.yml', 'README.md'):
        shutil.copy(ROOT / name, tmp_path / name)
    shutil.copytree(ROOT / 'docs', tmp_path / 'docs')
    shutil.copytree(ROOT / 'tools' / 'docs', tmp_path / 'tools' / 'docs')
    return tmp_path


def test_the_site_builds_strictly_with_every_page_and_the_readme_as_its_home(tmp_path):
    result = _build(ROOT / 'mkdocs.yml', tmp_path / 'site')
    assert result.returncode == 0, result.stderr[-3000:]
    pages = sorted(p.relative_to(ROOT / 'docs') for p in (ROOT / 'docs').rglob('*.md'))
    for page in pages:
        built = tmp_path / 'site' / ('index.html' if page.name == 'index.md' else
                                     page.with_suffix('') / 'index.html')
        assert built.is_file(), page
    home = (tmp_path / 'site' / 'index.html').read_text(encoding='utf-8')
    assert 'Two commands' in home and 'Where to go next' in home  # the README's sections


def test_the_reference_pages_name_everything_the_code_declares(tmp_path):
    """Generated as the site is built (tools/docs/hooks.py): every parameter of every node,
    every topic and service of the graph, every tool, every message and service type."""
    from eyerobot_bringup.launch import NODES
    from eyerobot_common import graph
    result = _build(ROOT / 'mkdocs.yml', tmp_path / 'site')
    assert result.returncode == 0, result.stderr[-3000:]

    def page(name: str) -> str:
        return html.unescape((tmp_path / 'site' / 'reference' / name / 'index.html')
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
    messages = page('messages')
    for path in (ROOT / 'eyerobot_msgs').glob('*/*.*'):
        if path.suffix in ('.msg', '.srv'):
            assert f'eyerobot_msgs/{path.suffix[1:]}/{path.stem}' in messages, path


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
