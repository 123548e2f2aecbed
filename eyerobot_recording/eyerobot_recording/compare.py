"""Two or more runs side by side: did a change make the controller better or worse?

    rows = compared([figures_a, figures_b])          # report() dicts, A first
    worse = regressions(figures_a, figures_b)        # what B does worse than A
    print(comparison_table(['A', 'B'], [figures_a, figures_b]))

The figures compared are report()'s (analysis.py), each with the direction that is
better. B is worse than A in a figure when it is worse by more than the tolerance:
`tolerance` (a share of A's value, 10 % by default) plus the figure's floor (an
absolute amount below which two runs are the same run for a user: FLOORS, in SI
units). Samples reached is a count: any sample fewer is worse. A figure A has and B
lacks (B never tracked, say) is worse; a figure A lacks is not compared.
"""

import math
from dataclasses import dataclass

DEFAULT_TOLERANCE = 0.10


@dataclass(frozen=True)
class Figure:
    key: str           # report()'s key
    label: str         # as the table prints it, with its unit
    scale: float       # SI value x scale = the printed value
    digits: int
    lower_is_better: bool
    floor: float       # [SI unit of the key] differences below this never count
    count: bool = False  # a count: no tolerance, any step the worse way counts


FIGURES = (
    Figure('samples_reached', 'samples reached', 1.0, 0, False, 0.0, count=True),
    Figure('tip_error_rms_m', 'tip error RMS [um]', 1e6, 4, True, 0.01e-6),
    Figure('tip_error_max_m', 'tip error max [um]', 1e6, 4, True, 0.01e-6),
    Figure('rcm_error_max_m', 'RCM error max [um]', 1e6, 4, True, 0.01e-6),
    Figure('trocar_force_rms_n', 'trocar force RMS [mN]', 1e3, 4, True, 0.01e-3),
    Figure('trocar_force_max_n', 'trocar force max [mN]', 1e3, 4, True, 0.01e-3),
    Figure('trace_sim_duration_s', 'time to trace [s, sim]', 1.0, 3, True, 0.01),
)
FIGURE_KEYS = tuple(f.key for f in FIGURES)
# Shown for the reader, never judged (they depend on the machine, not the controller).
INFORMATIVE = (
    Figure('samples_planned', 'samples planned', 1.0, 0, False, 0.0, count=True),
    Figure('path_distance_max_m', 'path distance max [um]', 1e6, 4, True, 0.01e-6),
    Figure('real_time_factor', 'sim s per wall s', 1.0, 3, False, 0.0),
    Figure('control_rate_wall_hz', 'servo_jp per wall s', 1.0, 0, False, 0.0),
    Figure('dropped_messages', 'dropped messages', 1.0, 0, True, 0.0, count=True),
)


@dataclass(frozen=True)
class Worse:
    """B worse than A in one figure, beyond the tolerance."""

    figure: Figure
    a: float | None
    b: float | None
    allowed: float | None  # the worst B that would have passed (SI)

    def __str__(self) -> str:
        f = self.figure
        if self.b is None:
            return f'{f.label}: none (A: {_value(f, self.a)}): the run has no such figure'
        bound = 'at most' if f.lower_is_better else 'at least'
        return (f'{f.label}: {_value(f, self.b)}, A {_value(f, self.a)}; allowed '
                f'{bound} {_value(f, self.allowed)}')


def _value(figure: Figure, value) -> str:
    if value is None:
        return '-'
    return f'{value * figure.scale:.{figure.digits}f}'


def _finite(value) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def regressions(a: dict, b: dict, tolerance: float = DEFAULT_TOLERANCE,
                floors: dict[str, float] | None = None) -> list[Worse]:
    """The figures in which run B (report() dict) is worse than run A beyond
    `tolerance` (a share of A's value) plus the figure's floor (FLOORS, overridden
    by `floors`: key -> SI value)."""
    if not (tolerance >= 0 and math.isfinite(tolerance)):
        raise ValueError(f'the tolerance must be a finite share >= 0, got {tolerance}')
    floors = floors or {}
    unknown = sorted(set(floors) - set(FIGURE_KEYS))
    if unknown:
        raise ValueError(f'no figure {", ".join(unknown)}; the figures: '
                         f'{", ".join(FIGURE_KEYS)}')
    found = []
    for figure in FIGURES:
        va, vb = _finite(a.get(figure.key)), _finite(b.get(figure.key))
        if va is None:
            continue  # nothing to hold B to
        floor = float(floors.get(figure.key, figure.floor))
        margin = floor if figure.count else tolerance * abs(va) + floor
        allowed = va + margin if figure.lower_is_better else va - margin
        if vb is None or (vb > allowed if figure.lower_is_better else vb < allowed):
            found.append(Worse(figure, va, vb, allowed))
    return found


def comparison_table(labels: list[str], runs: list[dict]) -> str:
    """The figures of each run in a column, A first, then each later run's difference
    from A (and in per cent where A is not 0)."""
    heads = ['figure'] + [f'{chr(65 + i) if i < 26 else i}: {label}'
                          for i, label in enumerate(labels)]
    heads += [f'{chr(65 + i) if i < 26 else i} - A' for i in range(1, len(labels))]
    rows = []
    for figure in FIGURES + INFORMATIVE:
        values = [_finite(run.get(figure.key)) for run in runs]
        row = [figure.label] + [_value(figure, v) for v in values]
        for v in values[1:]:
            row.append(_difference(figure, values[0], v))
        rows.append(row)
    widths = [max(len(str(r[i])) for r in [heads] + rows) for i in range(len(heads))]
    lines = ['  '.join(h.ljust(w) if i == 0 else h.rjust(w)
                       for i, (h, w) in enumerate(zip(heads, widths, strict=True)))]
    lines.append('  '.join('-' * w for w in widths))
    for row in rows:
        lines.append('  '.join(str(c).ljust(w) if i == 0 else str(c).rjust(w)
                               for i, (c, w) in enumerate(zip(row, widths, strict=True))))
    return '\n'.join(lines)


def _difference(figure: Figure, a: float | None, b: float | None) -> str:
    """B - A, and in per cent of A where A is more than the figure's floor (a share of
    a value that is nothing for a user, 1e-7 um say, would be a huge number of nothing)."""
    if a is None or b is None:
        return '-'
    text = f'{(b - a) * figure.scale:+.{figure.digits}f}'
    shown = 0.5 * 10 ** -figure.digits / figure.scale  # the least the table prints
    if abs(a) > max(figure.floor, shown) and not figure.count:
        text += f' ({(b - a) / abs(a) * 100:+.1f} %)'
    return text


def different_plans(runs: list[dict]) -> list[int]:
    """The runs (by position, after A) whose plan is not A's (report()'s plan_digest):
    their figures are not of the same path as A's."""
    first = runs[0].get('plan_digest')
    return [i for i, run in enumerate(runs) if i and run.get('plan_digest') != first]


def parse_floor(text: str) -> tuple[str, float]:
    """'tip_error_max_m=2e-8' -> ('tip_error_max_m', 2e-8); ValueError says what is wrong."""
    key, sep, value = text.partition('=')
    if not sep:
        raise ValueError(f'--floor {text!r}: expected FIGURE=VALUE (SI units), e.g. '
                         'tip_error_max_m=2e-8')
    if key not in FIGURE_KEYS:
        raise ValueError(f'--floor {text!r}: no figure {key!r}; the figures: '
                         f'{", ".join(FIGURE_KEYS)}')
    try:
        number = float(value)
    except ValueError:
        raise ValueError(f'--floor {text!r}: {value!r} is not a number') from None
    if not (number >= 0 and math.isfinite(number)):
        raise ValueError(f'--floor {text!r}: the floor must be a finite value >= 0')
    return key, number
