"""`eyerobot-demo --compare`: the control laws side by side on one shape, from their bags.

Each law traces the shape in a run of its own (the demo's, into OUT/<law>/); the figures
come from each run's bag (eyerobot_recording.analysis.report) and go into compare.md,
compare.json and compare.png, with each law's response to a 50 um step, in-process
(eyerobot_bringup.step_response). The jacobian law's three gains g = K T are over-damped,
critical and overshooting; the model they come from: docs/physics.md.
"""

import json
from dataclasses import dataclass
from pathlib import Path

from eyerobot_control import laws

UM, MN = 1e-6, 1e-3
GAIN_OVERDAMPED, GAIN_CRITICAL, GAIN_OVERSHOOTING = 0.1, 0.25, 0.6  # g = K T


@dataclass(frozen=True)
class Law:
    """A law as the comparison runs it: its name (a row, a run's folder), the
    controller's `law` and the gain it sets."""

    name: str
    law: str                         # the controller's law (eyerobot_control.laws)
    loop_gain: float | None = None   # g = K T of the jacobian law
    description: str = ''

    def config(self, control_period_s: float) -> dict:
        """The controller parameters this law sets (ControllerConfig fields). A law that
        does not hold the needle through the RCM (the seed's keep its orientation) pushes
        it through the trocar by design: the table measures how hard, so its trocar force
        limit is off."""
        config = {} if laws.get(self.law).holds_rcm else {'max_trocar_force_n': 0.0}
        if self.loop_gain is not None:
            config['jacobian_gain_per_s'] = self.loop_gain / control_period_s
        return config

    def parameters(self, control_period_s: float) -> list[str]:
        """The same as the launcher's changes, `controller.name=value`."""
        return [f'controller.{name}={value!r}'
                for name, value in self.config(control_period_s).items()]


LAWS = (
    Law('rcm', 'rcm', description='the tip on the path, the needle through the RCM'),
    Law('jacobian_overdamped', 'jacobian', GAIN_OVERDAMPED, 'g = K T = 0.1'),
    Law('jacobian_critical', 'jacobian', GAIN_CRITICAL, 'g = K T = 0.25'),
    Law('jacobian_overshooting', 'jacobian', GAIN_OVERSHOOTING, 'g = K T = 0.6'),
    Law('delta_ik', 'delta_ik', description="the seed's first controller"),
)
# Every other law installed (its package's entry point), once, as it is: compared when
# --laws names it (a plug-in is not part of the comparison everyone runs by default).
PLUG_INS = tuple(Law(name, name, description=law.description)
                 for name, law in laws.laws().items()
                 if name not in (laws.RCM, laws.JACOBIAN, laws.DELTA_IK))
LAW_NAMES = tuple(law.name for law in (*LAWS, *PLUG_INS))
COLUMNS = (  # (heading, key, scale, digits)
    ('samples reached', None, None, None),
    ('tip RMS [um]', 'tip_error_rms_m', UM, 2),
    ('tip max [um]', 'tip_error_max_m', UM, 2),
    ('RCM max [um]', 'rcm_error_max_m', UM, 2),
    ('force RMS [mN]', 'trocar_force_rms_n', MN, 3),
    ('force max [mN]', 'trocar_force_max_n', MN, 3),
    ('time > 7.5 mN', 'trocar_force_above_share', 0.01, 1),
    ('time to trace [s, sim]', 'trace_sim_duration_s', 1.0, 2),
)
STEP_COLUMNS = (  # from the step response (eyerobot_bringup.step_response)
    ('50 um step: reached [ms]', 'reach_time_s', 1e-3, 0),
    ('overshoot [um]', 'overshoot_m', UM, 2),
    ('settled at [um]', 'final_m', UM, 2),
)


def _cell(figures: dict | None, key, scale, digits) -> str:
    if figures is None:
        return 'failed'
    if key is None:
        return f"{figures['samples_reached']} / {figures['samples_planned']}"
    value = figures.get(key)
    if value is None:
        return '-'
    text = f'{value / scale:.{digits}f}'
    return f'{text} %' if key == 'trocar_force_above_share' else text


def markdown_table(rows: list[dict]) -> str:
    """The comparison as a Markdown table, a row per law."""
    lines = ['| law | ' + ' | '.join(c[0] for c in COLUMNS) + ' |',
             '|---|' + '---|' * len(COLUMNS)]
    steps = any(row.get('step') for row in rows)
    if steps:
        lines[0] += ' ' + ' | '.join(c[0] for c in STEP_COLUMNS) + ' |'
        lines[1] += '---|' * len(STEP_COLUMNS)
    for row in rows:
        label = row['law'] + (f" ({row['description']})" if row['description'] else '')
        line = f'| {label} | ' + ' | '.join(_cell(row['figures'], *c[1:]) for c in COLUMNS)
        if steps:
            line += ' | ' + ' | '.join(_step_cell(row.get('step'), *c[1:]) for c in STEP_COLUMNS)
        lines.append(line + ' |')
    return '\n'.join(lines) + '\n'


def _step_cell(step: dict | None, key, scale, digits) -> str:
    if step is None or step.get(key) is None:
        return '-'
    return f'{step[key] / scale:.{digits}f}'


def compare(args, scene) -> int:
    """Run the chosen laws one after the other and write the comparison; the exit code
    is that of the first run that failed, else 0."""
    from eyerobot_recording.plot import plot_comparison

    from .demo import INTERRUPTED, run_demo
    from .step_response import STEP_M, step_response

    chosen = list(LAWS) if args.laws is None else \
        [law for law in (*LAWS, *PLUG_INS) if law.name in args.laws.split(',')]
    args.out.mkdir(parents=True, exist_ok=True)
    rows, responses, code = [], [], 0
    for law in chosen:
        args.law = law.law
        out = args.out / law.name
        print(f'\n== {law.name}')
        result, figures = run_demo(args, out, scene, law.parameters(args.control_period),
                                   judge=False)  # the laws differ: the table judges
        code = code or result
        if result == INTERRUPTED:  # interrupted: stop here, write what there is
            break
        config = law.config(args.control_period)
        response = step_response(law.law, args.control_period, args.fidelity, config)
        responses.append((law.name, response.times_s, response.progress_m))
        rows.append({'law': law.name, 'controller_law': law.law, 'description': law.description,
                     'jacobian_gain_per_s': config.get('jacobian_gain_per_s'),
                     'fidelity': args.fidelity, 'shape': args.shape, 'figures': figures,
                     'bag': str(out / 'bag'),
                     'step': {'step_m': STEP_M, 'reach_time_s': response.reach_time_s,
                              'overshoot_m': response.overshoot_m,
                              'final_m': response.final_m}})
    (args.out / 'compare.json').write_text(json.dumps(rows, indent=2) + '\n')
    table = markdown_table(rows)
    (args.out / 'compare.md').write_text(
        f'{args.shape}, fidelity {args.fidelity}, control period '
        f'{args.control_period * 1e3:g} ms\n\n{table}')
    done = [(row['law'], Path(row['bag'])) for row in rows
            if (Path(row['bag']) / 'metadata.yaml').exists()]
    plot_comparison(done, args.out / 'compare.png', scene, steps=responses)
    print(f'\n{table}\nwrote {args.out}/: compare.md, compare.json, compare.png, '
          f"{', '.join(row['law'] for row in rows)}/")
    return code
