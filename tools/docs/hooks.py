"""MkDocs hooks of the docs site (mkdocs.yml `hooks`).

- The home page is the README, its links made relative to docs/, so the two never differ.
- The reference pages are generated from the code as the site is built, so they cannot
  drift from it: every node's parameters (its schema file), the graph's topics and
  services (eyerobot_common.graph), every command line tool's usage (its `--help`, and
  each subcommand's), the messages and services (eyerobot_msgs' definitions).
"""

import concurrent.futures
import importlib.metadata
import re
import subprocess
import sys
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / 'README.md'
HELP_TIMEOUT_S = 120.0


def on_page_markdown(markdown, page, config, files):
    if page.file.src_uri == 'index.md':
        return README.read_text(encoding='utf-8').replace('](docs/', '](')
    return markdown


def on_files(files, config):
    for name, make in (('reference/parameters.md', parameters_page),
                       ('reference/graph.md', graph_page),
                       ('reference/tools.md', tools_page),
                       ('reference/messages.md', messages_page)):
        files.append(File.generated(config, name, content=make()))
    return files


def _cell(text) -> str:
    return str(text).replace('|', '\\|').replace('\n', ' ')


def parameters_page() -> str:
    from eyerobot_bringup.launch import NODES
    from eyerobot_common.parameters import shown
    lines = ['# Parameters', '',
             "Every node's parameters, from its schema file (`<node>.params.yaml` beside "
             "the node's module, generate_parameter_library's format; "
             '`eyerobot_common.schema`), from which the node declares them: '
             '`-p NAME:=VALUE`, a params file, or `eyerobot-launch --set NODE.NAME=VALUE`; '
             'the live ones also with `eyerobot-ctl param set NODE NAME VALUE` while the '
             'node runs.', '']
    for name, spec in NODES.items():
        module = importlib.import_module(spec.module)
        source = Path(module.__file__).with_name(f'{name}.params.yaml')
        source = source.relative_to(source.parents[2])  # eyerobot_sim/eyerobot_sim/...
        lines += [f'## {name}', '', f'`{spec.script}`, node `{spec.node}`; schema '
                  f'`{source}`.', '',
                  '| parameter | default | takes | when | what |', '|---|---|---|---|---|']
        for p in spec.table:
            lines.append(f'| `{p.name}` | `{_cell(shown(p.default))}` | {_cell(p.allowed())} | '
                         f"{'read-only' if p.read_only else 'live'} | {_cell(p.description)} |")
        lines.append('')
    return '\n'.join(lines)


def graph_page() -> str:
    from eyerobot_common import graph
    lines = ['# Topics and services', '',
             'The graph\'s table (`eyerobot_common/graph.py`): every topic and service, its '
             'type and QoS (always reliable), who publishes or serves it.', '',
             '## Topics', '', '| topic | type | QoS | published by | what |',
             '|---|---|---|---|---|']
    for t in graph.TOPICS:
        qos = f"keep last {t.depth}" + (', transient local' if t.transient_local else '')
        lines.append(f'| `{t.name}` | `{t.type}` | {qos} | {_cell(t.publisher)} | '
                     f'{_cell(t.meaning)} |')
    lines += ['', '## Services', '', '| service | type | served by | what |', '|---|---|---|---|']
    for s in graph.SERVICES:
        lines.append(f'| `{s.name}` | `{s.type}` | {_cell(s.server)} | {_cell(s.meaning)} |')
    return '\n'.join(lines) + '\n'


def _tools() -> list[str]:
    return sorted({e.name for e in importlib.metadata.entry_points(group='console_scripts')
                   if e.name.startswith('eyerobot-')})


def _help(argv: tuple[str, ...]) -> str:
    program = Path(sys.executable).parent / argv[0]
    result = subprocess.run([str(program), *argv[1:], '--help'], capture_output=True,
                            text=True, timeout=HELP_TIMEOUT_S, stdin=subprocess.DEVNULL)
    if result.returncode != 0:
        raise RuntimeError(f'{" ".join(argv)} --help exited {result.returncode}: '
                           f'{result.stderr[-500:]}')
    return result.stdout.rstrip()


def subcommands(text: str) -> list[str]:
    """The subcommands an argparse help lists (`usage: ... COMMAND ...`): the names at the
    list's indent under its positional arguments."""
    usage = text.split('\n\n', 1)[0]
    if not re.search(r'\b[A-Z]+ \.\.\.', usage):
        return []
    block = text.partition('positional arguments:\n')[2].split('\n\n', 1)[0]
    return re.findall(r'^    ([a-z][\w-]*)(?: {2,}|$)', block, flags=re.M)


def _helps(argv: tuple[str, ...]) -> list[tuple[tuple[str, ...], str]]:
    """The help of `argv`, then of each of its subcommands, depth first."""
    text = _help(argv)
    found = [(argv, text)]
    for name in subcommands(text):
        found += _helps((*argv, name))
    return found


def tools_page() -> str:
    names = _tools()
    with concurrent.futures.ThreadPoolExecutor(max_workers=4) as pool:
        helps = list(pool.map(lambda name: _helps((name,)), names))
    lines = ['# Command line tools', '',
             'Each tool\'s `--help`, and each subcommand\'s, as it prints it (the nodes\' list '
             'their parameters; see also [Parameters](parameters.md)).', '']
    for tool in helps:
        for argv, text in tool:
            heading = '##' if len(argv) == 1 else '###'
            lines += [f'{heading} {" ".join(argv)}', '', '```text', text, '```', '']
    return '\n'.join(lines)


def messages_page() -> str:
    lines = ['# Messages and services', '',
             "eyerobot_msgs' definitions, each field with its unit and frame.", '']
    for kind, title in (('msg', 'Messages'), ('srv', 'Services')):
        lines += [f'## {title}', '']
        for path in sorted((ROOT / 'eyerobot_msgs' / kind).glob(f'*.{kind}')):
            lines += [f'### eyerobot_msgs/{kind}/{path.stem}', '', '```text',
                      path.read_text(encoding='utf-8').rstrip(), '```', '']
    return '\n'.join(lines)
