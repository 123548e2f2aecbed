"""Run a command-line tool's main() on many argument lists in one process: Python, rclpy
and the tool are imported once, not once per case (a process each took a second or two
on the 2-core machine).

Usage: cli_batch.py MODULE:FUNCTION CASES.json

CASES.json holds a list of argument lists. For each, main(argv) runs with sys.stdout and
sys.stderr captured, and one JSON line goes to the real stdout, in order: {"case": i,
"code": the exit code (main's return value, or SystemExit's), "stdout": ..., "stderr":
..., "traceback": the traceback of an exception main let out, else null}. A line
{"start": i} goes out first, so that a case that hangs can be named; SIGABRT prints
every thread's stack (faulthandler), to see where.
"""

import contextlib
import faulthandler
import importlib
import io
import json
import sys
import traceback


def run_case(main, argv) -> dict:
    out, err = io.StringIO(), io.StringIO()
    code, trace = None, None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None
                                                                    else 1)
        except BaseException:  # noqa: BLE001 (what the tool let out is the finding)
            trace = traceback.format_exc()
    return {'code': code, 'stdout': out.getvalue(), 'stderr': err.getvalue(),
            'traceback': trace}


def main() -> None:
    faulthandler.enable()
    target, cases_file = sys.argv[1:3]
    module, _, function = target.partition(':')
    tool = getattr(importlib.import_module(module), function)
    with open(cases_file, encoding='utf-8') as file:
        cases = json.load(file)
    real_stdout = sys.stdout
    for i, argv in enumerate(cases):
        print(json.dumps({'start': i}), file=real_stdout, flush=True)
        result = run_case(tool, argv)
        print(json.dumps({'case': i, **result}), file=real_stdout, flush=True)


if __name__ == '__main__':
    main()
