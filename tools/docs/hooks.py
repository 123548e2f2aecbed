"""MkDocs hooks of the docs site (mkdocs.yml `hooks`): the home page is the README, its
links made relative to docs/, so the two never differ."""

from pathlib import Path

README = Path(__file__).resolve().parents[2] / 'README.md'


def on_page_markdown(markdown, page, config, files):
    if page.file.src_uri == 'index.md':
        return README.read_text(encoding='utf-8').replace('](docs/', '](')
    return markdown
