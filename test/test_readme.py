"""README.md's commands run as written, as a new user would run them in a fresh clone.

Every command of README's fenced ``bash`` / ``sh`` / ``shell`` blocks is run, in the order of
the README, by bash in a scratch folder that looks like the clone (a link to each of its
top-level entries, the set-up ``.venv`` included, but a fresh ``out/``), so relative paths
resolve as in the clone and nothing it writes lands in the work tree. Lines ending in ``\\``
are joined; a line that is only a comment is not a command; ``export NAME=VALUE`` lines are
carried into the later commands of the same block, as a shell would. A command must exit 0,
and one with ``--json`` must print strict JSON (no NaN) on stdout.

The rule for commands that are not run as-is is a tag in the command's trailing comment:

``[until Ctrl-C]``
    the command runs until it is stopped (the node, ``make run``): it is started in its own
    process group, must print a first line (stdout or stderr) and still be running then, and
    must end cleanly on SIGINT (status 0, or make's re-raised SIGINT; no traceback).
``[not tested: REASON]``
    skipped, with REASON (e.g. it needs the ``ros2`` CLI of a ROS 2 install, or it is the test
    command itself).

Any other command, such as one added to README later, is run.

Also checked, so that the documentation stays true to the code: every README block begins with
``export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``; README stays within 250 lines; its topic
table says what ``spindle_sim/interface.py`` says; the relative links (and #anchors) of README,
CHANGELOG, MODEL.md and docs/ resolve; docs/cli.md names every subcommand, every flag that
``spindle-sim SUBCOMMAND --help`` lists and every key of the ``--json`` outputs of short runs;
docs/ros.md's parameter table lists every parameter with its declared default.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / 'README.md'
VENV_BIN = Path(sys.executable).parent
SHELLS = ('bash', 'sh', 'shell')
UNTIL_CTRL_C = '[until Ctrl-C]'
NOT_TESTED = re.compile(r'\[not tested: ([^\]]+)\]')
# a command that starts a ROS 2 process (a DDS participant)
ROS_PROCESS = re.compile(r'(^|[\s/])(spindle_node|spindle_replay|ros2|colcon test)(\s|$)|'
                         r'(^|\s)make (run|test)\b')
RUN_TIMEOUT_S = 600.0          # a short command on a loaded 2-core machine
FIRST_LINE_TIMEOUT_S = 180.0   # a long-running command's first output (imports, numba cache)
STOP_TIMEOUT_S = 60.0


@dataclass
class Command:
    line: int                   # README line where it starts
    text: str                   # as bash gets it (continuations joined)
    env: list = field(default_factory=list)      # export lines before it in its block

    @property
    def skip_reason(self) -> str | None:
        m = NOT_TESTED.search(self.text)
        return m.group(1).strip() if m else None

    @property
    def until_ctrl_c(self) -> bool:
        return UNTIL_CTRL_C in self.text

    @property
    def id(self) -> str:
        words = self.text.split('#')[0].split()
        return f'L{self.line}:' + ' '.join(words[:3])


def shell_blocks(text: str):
    """(first line number, lines) of every fenced shell block of a markdown text."""
    blocks, lines, start, inside = [], [], 0, False
    for n, line in enumerate(text.splitlines(), 1):
        fence = re.match(r'^\s*```\s*(\S*)', line)
        if fence and not inside:
            inside, start, lines = True, n + 1, []
            shell = fence.group(1).lower() in SHELLS
        elif fence and inside:
            inside = False
            if shell:
                blocks.append((start, lines))
        elif inside:
            lines.append(line)
    assert not inside, 'README.md: a fenced block is not closed'
    return blocks


def commands(text: str) -> list[Command]:
    """Every command of the shell blocks, continuations joined, comment lines dropped."""
    out = []
    for start, lines in shell_blocks(text):
        env, buf, first = [], [], None
        for n, line in enumerate(lines, start):
            if not buf and (not line.strip() or line.lstrip().startswith('#')):
                continue
            if not buf:
                first = n
            if line.rstrip().endswith('\\') and '#' not in line:
                buf.append(line.rstrip()[:-1])
                continue
            buf.append(line)
            cmd = ' '.join(s.strip() for s in buf)
            buf = []
            if re.match(r'^export\s+\w+=', cmd):
                env.append(cmd.split('#')[0].strip())
            out.append(Command(first, cmd, list(env)))
        assert not buf, f'README.md line {first}: a continued line with nothing after it'
    return out


TEXT = README.read_text(encoding='utf-8')
COMMANDS = commands(TEXT)


@pytest.fixture(scope='module')
def clone(tmp_path_factory):
    """A scratch folder that looks like the clone: links to its entries, its own out/."""
    if not (ROOT / '.venv' / 'bin' / 'spindle-sim').exists():
        pytest.skip('no set-up .venv in the work tree (make setup)')
    d = tmp_path_factory.mktemp('clone')
    for entry in ROOT.iterdir():
        if entry.name not in ('out', '.git'):
            (d / entry.name).symlink_to(entry)
    return d


def _env():
    env = dict(os.environ)
    # as in a fresh shell: no venv of the caller's active, not inside the caller's make
    # (make test runs these tests: a sub-make would print 'Entering directory' lines)
    for name in ('VIRTUAL_ENV', 'MAKEFLAGS', 'MFLAGS', 'MAKELEVEL', 'MAKEOVERRIDES'):
        env.pop(name, None)
    env['MPLBACKEND'] = 'Agg'
    return env


def _script(cmd: Command) -> str:
    return '\n'.join(['set -e', *cmd.env, cmd.text]) + '\n'


def _needs_make_setup(clone: Path, cmd: Command) -> str | None:
    """make's targets would reinstall into the scratch folder: only run on a set-up tree."""
    if not re.match(r'^make\b', cmd.text):
        return None
    r = subprocess.run(['make', '-q', 'setup'], cwd=clone, env=_env(),
                       capture_output=True, text=True)
    return None if r.returncode == 0 else 'the .venv is not up to date: run make setup first'


def _make_recipe(clone: Path, cmd: Command) -> list[str]:
    """The lines make echoes for a make command (make -n), else none."""
    if not re.match(r'^make\b', cmd.text):
        return []
    words = shlex.split(cmd.text, comments=True)
    r = subprocess.run([words[0], '-n', *words[1:]], cwd=clone, env=_env(),
                       capture_output=True, text=True)
    return [line.strip() for line in r.stdout.splitlines() if line.strip()]


def test_readme_is_short():
    n = len(TEXT.splitlines())
    assert n <= 250, f'README.md has {n} lines (at most 250: the rest belongs in docs/)'


def test_readme_has_commands():
    ran = [c for c in COMMANDS if c.skip_reason is None]
    assert any('spindle-sim' in c.text and '--json' in c.text for c in ran)
    assert any(c.until_ctrl_c and 'spindle_node' in c.text for c in ran)
    assert any(c.text.startswith('make run') for c in ran)
    # .ci/run calls the test command README gives
    assert any(c.text.startswith('make test') for c in COMMANDS)
    assert re.search(r'^make test\b', (ROOT / '.ci' / 'run').read_text(), re.M)


def test_every_block_keeps_discovery_local_first():
    """README's rule: each block of commands sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST first."""
    for start, lines in shell_blocks(TEXT):
        first = next((x.strip() for x in lines if x.strip() and not x.lstrip().startswith('#')),
                     '')
        assert first.split('#')[0].strip() == 'export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST', (
            f'README.md line {start}: the block does not begin with '
            'export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST')


def test_every_ros_command_keeps_discovery_local():
    """README's rule: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST before any ROS process."""
    for cmd in COMMANDS:
        if ROS_PROCESS.search(cmd.text.split('#')[0]):
            assert 'export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in cmd.env, (
                f'README.md line {cmd.line}: {cmd.text!r} starts a ROS process without '
                'export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST earlier in its block')


def _slug(heading: str) -> str:
    """GitHub's anchor of a markdown heading."""
    text = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return text.replace(' ', '-')


def _anchors(path: Path) -> set:
    text = re.sub(r'^```.*?^```', '', path.read_text(encoding='utf-8'), flags=re.M | re.S)
    return {_slug(h) for h in re.findall(r'^#+ (.+)$', text, re.M)}


DOCS = [README, ROOT / 'CHANGELOG.md', ROOT / 'MODEL.md', *sorted((ROOT / 'docs').glob('*.md'))]


@pytest.mark.parametrize('doc', DOCS, ids=[str(d.relative_to(ROOT)) for d in DOCS])
def test_doc_links_resolve(doc: Path):
    """Every relative link of README, CHANGELOG, MODEL.md and docs/ names a file that exists,
    and its #anchor a heading of that file."""
    text = re.sub(r'^```.*?^```', '', doc.read_text(encoding='utf-8'), flags=re.M | re.S)
    bad = []
    for target, anchor in re.findall(r'\]\(([^)#\s]*)(?:#([^)\s]*))?\)', text):
        if '://' in target or target.startswith('mailto:'):
            continue
        path = (doc.parent / target).resolve() if target else doc
        if not path.exists():
            bad.append(f'{target}: no such file')
        elif anchor and path.suffix == '.md' and anchor not in _anchors(path):
            bad.append(f'{target}#{anchor}: no such heading')
    assert not bad, f'{doc.relative_to(ROOT)}: ' + '; '.join(bad)


def _run_until_ctrl_c(clone: Path, cmd: Command) -> None:
    """Start, wait for its first line (of stdout when it prints a status line), Ctrl-C."""
    p = subprocess.Popen(['bash', '-c', _script(cmd)], cwd=clone, env=_env(),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    seen = {'out': [], 'err': []}
    cv = threading.Condition()
    # the node's --status line (make run uses it) says it runs; else any first line; never
    # make's echo of its recipe lines (what make -n prints)
    status = '--status' in cmd.text or cmd.text.startswith('make run')
    want = ('out',) if status else ('out', 'err')
    echo = set(_make_recipe(clone, cmd))

    def pump(stream, key):
        for line in stream:
            with cv:
                if line.strip() not in echo and not re.match(r'make(\[\d+\])?: ', line):
                    seen[key].append(line)
                cv.notify_all()
        with cv:
            cv.notify_all()
    threads = [threading.Thread(target=pump, args=(p.stdout, 'out'), daemon=True),
               threading.Thread(target=pump, args=(p.stderr, 'err'), daemon=True)]
    for t in threads:
        t.start()
    try:
        with cv:
            got = cv.wait_for(lambda: any(seen[k] for k in want) or p.poll() is not None,
                              FIRST_LINE_TIMEOUT_S)
        err = ''.join(seen['err'])
        assert p.poll() is None, (f'README.md line {cmd.line}: {cmd.text!r} ended by itself '
                                  f'(status {p.returncode}): {err[-2000:]}')
        assert got, (f'README.md line {cmd.line}: no output in {FIRST_LINE_TIMEOUT_S:g} s: '
                     f'{err[-2000:]}')
        os.killpg(p.pid, signal.SIGINT)          # Ctrl-C: the whole foreground group
        rc = p.wait(STOP_TIMEOUT_S)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        for t in threads:
            t.join(5.0)
    err = ''.join(seen['err'])
    assert 'Traceback' not in err, err[-3000:]
    # make re-raises the SIGINT it got once its child ended (the node itself exits 0)
    ok = (0,) + ((-signal.SIGINT, 130) if cmd.text.startswith('make') else ())
    assert rc in ok, f'README.md line {cmd.line}: status {rc} after SIGINT: {err[-2000:]}'


@pytest.mark.parametrize('cmd', COMMANDS, ids=[c.id for c in COMMANDS])
def test_readme_command(cmd: Command, clone: Path):
    """Each README command as written (in README order: later ones use earlier outputs)."""
    if cmd.skip_reason:
        pytest.skip(cmd.skip_reason)
    why = _needs_make_setup(clone, cmd)
    if why:
        pytest.skip(why)
    if cmd.until_ctrl_c:
        _run_until_ctrl_c(clone, cmd)
        return
    r = subprocess.run(['bash', '-c', _script(cmd)], cwd=clone, env=_env(),
                       capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert r.returncode == 0, (f'README.md line {cmd.line}: {cmd.text!r} exit {r.returncode}\n'
                               f'{r.stderr[-3000:]}')
    assert 'Traceback' not in r.stderr, r.stderr[-3000:]
    if '--json' in shlex.split(cmd.text, comments=True):
        json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f'{c} in --json output'))


# -- docs/cli.md names every subcommand and every flag -------------------------------------
def _help(*args) -> str:
    env = dict(_env(), COLUMNS='1000')          # no line wrapped (textwrap splits at '-')
    r = subprocess.run([str(VENV_BIN / 'spindle-sim'), *args, '--help'], capture_output=True,
                       text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    return r.stdout


def _subcommands() -> list[str]:
    text = _help()
    m = re.search(r'\{([a-z0-9,-]+)\}', text)
    if m:
        return m.group(1).split(',')
    return re.findall(r'^ {2,4}([a-z][a-z0-9-]+)\s', text.split('options:')[0], re.M)


def test_cli_doc_names_every_subcommand_and_flag():
    if not (VENV_BIN / 'spindle-sim').exists():
        pytest.skip("spindle-sim is not installed in this interpreter's venv")
    doc = (ROOT / 'docs' / 'cli.md').read_text(encoding='utf-8')
    subs = _subcommands()
    assert len(subs) >= 10, subs
    missing = []
    for sub in subs:
        if f'`{sub}' not in doc:
            missing.append(sub)
        section = re.search(rf'^## `{re.escape(sub)}\b.*?(?=^## |\Z)', doc, re.M | re.S)
        body = section.group(0) if section else ''
        # the options argparse lists, one a line (not flags named in help texts)
        for flag in sorted(set(re.findall(r'^ {2}(?:-\w, )?(--[a-z][a-z0-9-]*)', _help(sub),
                                          re.M))):
            if flag != '--help' and not re.search(rf'(?<![\w-]){flag}(?![\w-])', body):
                missing.append(f'{sub} {flag}')
    assert not missing, f'docs/cli.md does not name: {", ".join(missing)}'


def test_ros_doc_lists_every_parameter_with_its_default():
    """docs/ros.md's parameter table: every parameter the node declares, its default as
    declared (the spec table the descriptors are made from)."""
    from spindle_sim.engine.settings import SPECS
    doc = (ROOT / 'docs' / 'ros.md').read_text(encoding='utf-8')
    rows = dict(re.findall(r'^\| `([a-z_.0-9]+)` \| (?:double|string|integer|bool) \| ([^|]*) \|',
                           doc, re.M))
    wrong = []
    for spec in SPECS:
        if spec.name not in rows:
            wrong.append(f'{spec.name}: no row')
            continue
        shown = rows[spec.name].strip()
        want = ("''" if spec.default == '' else str(spec.default).lower()
                if isinstance(spec.default, bool) else str(spec.default))
        if shown != want:
            wrong.append(f'{spec.name}: {shown} in the table, {want} declared')
    assert not wrong, 'docs/ros.md parameter table: ' + '; '.join(wrong)


def test_readme_topic_table_is_the_interface_table():
    """README's topic table says what spindle_sim/interface.py says: type, QoS, rate."""
    from spindle_sim.interface import TOPICS
    rows = {}
    for line in TEXT.splitlines():
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        if len(cells) == 6 and cells[0].startswith('`') and cells[1].startswith('`'):
            rows[cells[0].strip('`')] = cells
    wrong = []
    for t in TOPICS:
        if t.name not in rows:
            wrong.append(f'{t.name}: no row')
            continue
        name, typ, qos, _units, rate, _tools = rows[t.name]
        if typ.strip('`') != t.type.replace('/msg/', '/'):
            wrong.append(f'{t.name}: type {typ}, the table {t.type}')
        words = [t.qos.reliability.replace('_', ' ')]
        if t.qos.durability != 'volatile':
            words.append(t.qos.durability.replace('_', ' '))
        want = ', '.join(words + [f'keep last {t.qos.depth}'])
        if qos != want:
            wrong.append(f'{t.name}: QoS {qos!r}, the table {want!r}')
        if rate != t.rate:
            wrong.append(f'{t.name}: rate {rate!r}, the table {t.rate!r}')
    assert not wrong, 'README.md topic table: ' + '; '.join(wrong)


# -- docs/cli.md names the keys of every --json output it documents (short runs) ----------
JSON_RUNS = [
    ('stiffness', ['stiffness', '--bearing', '7009C', '--speed-rpm', '10000',
                   '--clearance-um', '0', '10', '--interference-um', '2', '20']),
    ('simulate', ['simulate', '--duration-s', '0.3']),
    ('simulate', ['simulate', '--duration-s', '0.3', '--out', 'run.mcap']),
    ('spectrum', ['spectrum', '--duration-s', '0.3']),
    ('poincare', ['poincare', '--revs', '40', '--transient-revs', '20']),
    ('fitmap', ['fitmap', '--speed-rpm', '4500', '--clearance-um', '2', '6',
                '--interference-um', '10', '--revs', '40', '--transient-revs', '20',
                '--no-progress']),
    ('bearing-frequencies', ['bearing-frequencies', '--bearing', '7009C', '--speed-rpm',
                             '10000']),
    ('analyze', ['analyze', 'run.mcap']),
    ('mcap-recover', ['mcap-recover', 'run.mcap', 'copy.mcap']),
]


def _keys(value, prefix=''):
    """Keys of a JSON output: the top level, and those of rows (lists of objects)."""
    out = set()
    if isinstance(value, dict):
        for k, v in value.items():
            out.add(k)
            if isinstance(v, list) and v and isinstance(v[0], dict):
                out |= set(v[0])
    return out


def test_cli_doc_names_every_json_key(tmp_path):
    if not (VENV_BIN / 'spindle-sim').exists():
        pytest.skip("spindle-sim is not installed in this interpreter's venv")
    doc = (ROOT / 'docs' / 'cli.md').read_text(encoding='utf-8')
    missing = []
    for sub, args in JSON_RUNS:
        r = subprocess.run([str(VENV_BIN / 'spindle-sim'), *args, '--json'], cwd=tmp_path,
                           capture_output=True, text=True, timeout=RUN_TIMEOUT_S, env=_env())
        assert r.returncode == 0, f'spindle-sim {" ".join(args)}: {r.stderr[-2000:]}'
        section = re.search(rf'^## `{re.escape(sub)}`.*?(?=^## |\Z)', doc, re.M | re.S)
        body = section.group(0) if section else ''
        for key in sorted(_keys(json.loads(r.stdout))):
            if not re.search(rf'`{re.escape(key)}`', body):
                missing.append(f'{sub}: {key}')
    assert not missing, f'docs/cli.md does not name these --json keys: {", ".join(missing)}'
