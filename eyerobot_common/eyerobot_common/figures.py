"""Picture files, alike for every command that writes one (`-o FILE`).

    fmt = figure_format('plot.svg')   # 'svg'; ValueError naming every format otherwise
    save_image('scene.pdf', rgb)       # an (H, W, 3) uint8 picture in that format

The format follows the file's extension: any that matplotlib writes (png, svg, pdf,
jpg, ...). matplotlib is imported only when a picture is written.
"""

from pathlib import Path


def supported_formats() -> list[str]:
    """The extensions matplotlib writes, sorted ('eps', 'jpeg', 'jpg', 'pdf', 'png', ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return sorted(FigureCanvasBase.get_supported_filetypes())


def figure_format(path: str | Path) -> str:
    """The format of a file name's extension ('png', 'svg', ...); ValueError with the
    formats there are for an extension matplotlib does not write (or none)."""
    formats = supported_formats()
    suffix = Path(path).suffix.lower().lstrip('.')
    if suffix not in formats:
        given = f'.{suffix}' if suffix else 'no extension'
        raise ValueError(f'{path}: cannot write a picture as {given}; the formats: '
                         f'{", ".join("." + f for f in formats)}')
    return suffix


def save_image(path: str | Path, rgb) -> Path:
    """Write an (H, W, 3) uint8 picture in the format of `path`'s extension (no pyplot
    state: matplotlib's Agg canvas)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fmt = figure_format(path)
    height, width = rgb.shape[:2]
    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    fig.figimage(rgb, resize=False)
    fig.savefig(path, format=fmt, dpi=dpi)
    return Path(path)
