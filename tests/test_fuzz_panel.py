"""Fuzz: the web panel's WebSocket, on the running graph: what a page (or anything else)
may send.

Uploads under nasty names, bad jogs, unknown ops and fields, bad ids, not JSON, binary:
each answered (with its id, if it has one), none carried out; one too large closes the page;
the robot still (the rule for bad input: tests/fuzzing.py).
"""

import asyncio
import json
import random
import time
from collections import Counter
from pathlib import Path

import aiohttp
import pytest
from fuzzing import ANSWER_TIMEOUT_S, MAX_LINE, Stillness, alive, nasty_text, shape_loads
from fuzzing import fuzz_graph as fuzz_graph
from fuzzing import views as views
from graph_testing import TOKEN
from ros_testing import STARTUP_TIMEOUT_S

pytestmark = pytest.mark.ros

PANEL_MESSAGES = 80  # seeded cases, besides the hand-picked ones
PANEL_RATE_PER_S = 15  # the panel refuses a page's 21st command in a second


def _garbage_shape_text(rng) -> str:
    """The text of a shape file the planner refuses."""
    text = rng.choice(['nan nan\n1 1\n', '1\n2\n', 'x y\n', '0 0\n' * 3,
                       ''.join(chr(rng.randrange(32, 0x2fff)) for _ in range(200)),
                       '1 2 3 4 5\n' * 4, '0 0\n1,1\n', '\x00\x00', '1e400 0\n0 1\n'])
    return text if text.strip() else 'x'


def _panel_message(rng, folder: Path) -> tuple[str, bool]:
    """A message for the panel and whether it carries an id (its answer or error names it);
    never a command that would move the robot or change the plan."""
    kind = rng.random()
    id_ = rng.randrange(1, 2 ** 40)
    if kind < 0.3:  # an upload the planner refuses, under nasty names
        text = _garbage_shape_text(rng)
        probe = folder / 'probe.txt'
        probe.write_text(text, encoding='utf-8', errors='surrogatepass')
        if shape_loads(str(probe)):
            text = 'nan nan\n'
        name = rng.choice(['..', '.', '', '/', 'a\x00b', '\u00e9' * 150, '\ud800.txt',
                           '../../x.txt', 'x' * 250, 'dir/', nasty_text(rng)[:100], 'ok.txt'])
        return json.dumps({'id': id_, 'op': 'shape', 'file': text, 'filename': name}), True
    if kind < 0.45:  # moves the delta node does not pass (it follows the planner), or bad
        key = rng.choice(['dx_um', 'dy_um', 'dz_um'])
        value = rng.choice([rng.uniform(-900, 900), 10 ** 400, 1e308, 2000, 0, True, 'x',
                            None, [1]])
        return json.dumps({'id': id_, 'op': 'jog', key: value}), True
    if kind < 0.6:  # ops the panel does not know, fields it does not take, names not shapes
        op = rng.choice(['fly', '', 'ENTER', 'shape', 'jog', 'trace', 'enter', 'retract',
                         None, 5, ['hold']])
        extra = {'now': 1} if op in ('trace', 'enter', 'retract', 'jog') else \
            {'name': rng.choice(['star', '../heart', 'HEART', 'heart ', nasty_text(rng)])} \
            if op == 'shape' else {}
        return json.dumps({'id': id_, 'op': op, **extra}), True
    if kind < 0.75:  # not a command's id
        return json.dumps({'id': rng.choice([-1, 2 ** 53, 1.5, '1', None, True]),
                           'op': 'hold'}), False
    if kind < 0.9:
        return rng.choice([nasty_text(rng), '[' * rng.randrange(1, 300_000), 'null', '[]',
                           '{"id": 1, "op": "jog", "dx_um": 1' + '0' * 5000 + '}']), False
    return bytes(rng.randrange(256) for _ in range(rng.randrange(50))), False


async def _panel_page(session, url: str, timeout_s: float = STARTUP_TIMEOUT_S):
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return await session.ws_connect(f'{url}/ws?token={TOKEN}', max_msg_size=0)
        except aiohttp.ClientError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.3)


async def _reply(ws, timeout_s: float = ANSWER_TIMEOUT_S) -> dict:
    """The next answer or error (the states in between are skipped)."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        message = await ws.receive(timeout=left)
        if message.type != aiohttp.WSMsgType.TEXT:
            raise ConnectionError(f'the panel closed the page: {message.type} {message.data}')
        data = json.loads(message.data)
        if data['type'] in ('answer', 'error'):
            return data
    raise AssertionError('no answer within the timeout')


def test_fuzzed_panel_messages_are_each_answered_and_nothing_moves(fuzz_graph, views,
                                                                   tmp_path):
    node, graph = fuzz_graph
    ports, children = views
    rng = random.Random(20261220)
    still = Stillness(node)
    url = f'http://127.0.0.1:{ports["panel"]}'
    hand_picked = [  # each was left without an answer (the panel's task died)
        (json.dumps({'id': 1, 'op': 'jog', 'dx_um': 10 ** 400}), True),
        ('[' * 200_000 + ']' * 200_000, False),
        (json.dumps({'id': 2, 'op': 'shape', 'file': 'nan nan\n', 'filename': '..'}), True),
        (json.dumps({'id': 3, 'op': 'shape', 'file': 'nan nan\n', 'filename': 'a\x00b'}),
         True),
        (json.dumps({'id': 4, 'op': 'shape', 'file': 'nan\ud800\n', 'filename': 'a.txt'}),
         True),
        (json.dumps({'id': 5, 'op': 'shape', 'file': 'nan\n', 'filename': '\u00e9' * 150}),
         True)]
    cases = hand_picked + [_panel_message(rng, tmp_path) for _ in range(PANEL_MESSAGES)]
    outcome = Counter()

    async def scenario():
        async with aiohttp.ClientSession() as session:
            ws = await _panel_page(session, url)
            deadline = time.monotonic() + STARTUP_TIMEOUT_S
            while True:  # the panel sees the graph
                message = json.loads((await ws.receive(timeout=STARTUP_TIMEOUT_S)).data)
                if message['type'] == 'state' and message['graph']['up']:
                    break
                assert time.monotonic() < deadline, message
            sent = []
            for text, has_id in cases:
                sent = [t for t in sent if time.monotonic() - t < 1.0]
                if len(sent) >= PANEL_RATE_PER_S:
                    await asyncio.sleep(1.0 - (time.monotonic() - sent[0]))
                sent.append(time.monotonic())
                if isinstance(text, bytes):
                    await ws.send_bytes(text)
                else:
                    await ws.send_str(text)
                reply = await _reply(ws)
                expected = json.loads(text).get('id') if has_id else None
                assert reply['id'] == expected and reply.get('ok') is not True, (text[:200],
                                                                                  reply)
                assert '\n' not in reply['text'] and len(reply['text']) <= MAX_LINE, reply
                outcome[reply['type']] += 1
            # One too large for the panel: the WebSocket's refusal, the page closed (1009).
            await ws.send_str('{"id": 9, "op": "shape", "file": "' + 'x' * (2 << 20) + '"}')
            # (States sent before the panel read it may come first.)
            deadline = time.monotonic() + ANSWER_TIMEOUT_S
            while (closed := await ws.receive(timeout=ANSWER_TIMEOUT_S)).type == \
                    aiohttp.WSMsgType.TEXT and json.loads(closed.data)['type'] == 'state':
                assert time.monotonic() < deadline, 'states, and the page not closed'
            assert closed.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED,
                                   aiohttp.WSMsgType.CLOSING), closed
            outcome['closed: too large'] += 1
            # Still serving: a new page, a command answered by the graph.
            ws = await _panel_page(session, url)
            await ws.send_json({'id': 10, 'op': 'resume'})
            reply = await _reply(ws)
            assert reply['type'] == 'answer' and reply['id'] == 10 and not reply['ok'], reply
            await ws.close()
    asyncio.run(asyncio.wait_for(scenario(), 300))
    alive(children)
    graph.alive()
    still.check()
    print(f'\nfuzz: web panel, {len(cases) + 1} messages ({len(hand_picked)} hand-picked): '
          f'{dict(outcome)}; each answered, none carried out, the robot did not move')


