"""Make the stored reference run that tests/test_demo_end_to_end.py holds the graph to.

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python tools/reference_bag.py

Runs `eyerobot-demo` (the default heart on the realistic simulator, in lockstep:
deterministic) into a temporary directory and copies the topics that
`eyerobot-bag compare` reads (the plan, the samples' shape, the controller's
statuses, the true tip, the trocar force, the simulator's status) into
tests/data/reference_heart/, a bag directory of its own: the CDR bytes and log times
as recorded, the publishers' QoS and type hashes kept. Run it again, and commit the
result with the reason, when a change makes the controller better on purpose.
"""

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from eyerobot_common import graph
from eyerobot_recording import open_bag
from eyerobot_recording.reader import iter_messages
from eyerobot_recording.writer import BagWriter

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / 'tests' / 'data' / 'reference_heart'
TOPICS = (graph.PLANNED_PATH, graph.PATH_SAMPLE, graph.CONTROLLER_STATUS, graph.SIM_TIP_POSE,
          graph.SIM_TROCAR_FORCE, graph.SIM_STATUS)
DEMO_OPTIONS = ('--shape', 'heart')  # the README's `make demo`, realistic by default


def copy_topics(source, target: Path, topics=TOPICS) -> int:
    """Copy `topics` of the bag `source` into a new bag directory `target`; returns the
    number of messages copied."""
    bag = open_bag(source)
    if bag.recovered:
        raise SystemExit(f'{source}: a recovered bag is no reference: {bag.problems}')
    names = [t.name for t in topics]
    missing = [name for name in names if name not in bag.topics]
    if missing:
        raise SystemExit(f'{source} lacks {", ".join(missing)}')
    writer = BagWriter(target)
    for name in names:
        info = bag.topics[name]
        writer.add_topic(name, info.type, list(info.qos_profiles), info.type_hash)
    count = 0
    for raw in iter_messages(bag, names):
        writer.write(raw.topic, raw.data, raw.log_time_ns)
        count += 1
    writer.close({'source': 'tools/reference_bag.py: eyerobot-demo '
                  + ' '.join(DEMO_OPTIONS)})
    return count


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--from-bag', metavar='BAG', type=Path,
                        help='copy from this demo bag instead of running the demo')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        source = args.from_bag
        if source is None:
            out = Path(scratch) / 'demo'
            demo = shutil.which('eyerobot-demo', path=str(Path(sys.executable).parent))
            subprocess.run([demo, *DEMO_OPTIONS, '--out', str(out)], check=True)
            source = out / 'bag'
        if REFERENCE.exists():
            shutil.rmtree(REFERENCE)
        count = copy_topics(source, REFERENCE)
    size = sum(p.stat().st_size for p in REFERENCE.iterdir())
    print(f'wrote {REFERENCE.relative_to(ROOT)}/: {count} messages, {size / 1e6:.2f} MB')
    return 0


if __name__ == '__main__':
    sys.exit(main())
